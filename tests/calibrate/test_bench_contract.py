"""The bench contract over the virtual bench and the bus bench against ``rigdaq emulate``
(tests/bench_contract.py): a force setpoint reaches the cell and the reference; every frame
goes to the sink and the setpoints follow the one set of setpoint rules; a rig that falls
silent fails the phase with a BusError; close is safe twice; the bus bench ends its phases and
its session in hold (the virtual bench has no real-time actuator to hold)."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from rigdaq.bus.setpoint import Mode
from rigdaq.devices import Bench
from rigdaq.errors import BusError

from ..bench_contract import KINDS, RATE, BenchLink, load_phase


@pytest.fixture(params=KINDS)
def link(request, tmp_path):
    lk = BenchLink(request.param, tmp_path)
    yield lk
    lk.close()


def test_a_force_setpoint_reaches_the_cell_and_the_reference(link):
    bench = link.open()
    assert isinstance(bench, Bench) and bench.rate == RATE
    phase = load_phase(bench.rate)
    data = bench.drive(phase)
    assert len(data) >= phase.command.size  # the bus bench holds the last value a little longer
    assert np.all(np.diff(data.sample) == 1) and not data.overload.any()
    # the dwell at -5 kN, well inside it whatever the link's latency
    dwell = slice(int(2.3 * RATE), int(3.3 * RATE))
    assert np.median(data.reference[dwell]) == pytest.approx(-5000.0, rel=0.02)
    rest = data.ratio[: int(0.8 * RATE)]
    assert abs(np.median(data.ratio[dwell]) - np.median(rest)) > 1e-5  # the cell felt it
    assert abs(np.corrcoef(data.ratio, data.reference)[0, 1]) > 0.99
    assert np.median(np.abs(data.reference[-10:])) < 100.0  # and the load came off


def test_every_frame_goes_to_the_sink_by_the_setpoint_rules(link):
    bench = link.open()
    phase = load_phase(bench.rate)
    bench.drive(phase)
    bench.close()
    sent = link.sink.sent()
    assert len(sent) >= phase.command.size and link.sink.received() >= 3 * phase.command.size
    codec = link.codec()
    sp = [codec.decode(m) for m in sent if codec.matches(m)]
    assert len(sp) == len(sent)
    beats = np.array([s.heartbeat for s in sp])
    counters = np.array([s.counter for s in sp])
    assert np.all(np.diff(beats) % 256 == 1)  # the heartbeat with every frame
    assert set((np.diff(counters) % 65536).tolist()) <= {0, 1}  # the counter with new values
    assert counters[-1] - counters[0] >= phase.command.size - 1
    forces = np.array([s.displacement for s in sp])
    assert forces.min() == pytest.approx(-5000.0, abs=1.0)


def test_a_silent_rig_fails_the_phase_with_a_bus_error(link):
    bench = link.open()
    bench.drive(load_phase(bench.rate))
    link.silence()
    with pytest.raises(BusError):
        bench.drive(load_phase(bench.rate))
    bench.close()


def test_close_is_safe_twice_and_a_bench_is_a_context_manager(link):
    with link.open() as bench:
        bench.drive(load_phase(bench.rate, -1000.0))
    bench.close()
    bench.close()


@pytest.mark.parametrize("link", ["bus"], indirect=True)
def test_the_bus_bench_ends_each_phase_and_the_session_in_hold(link):
    bench = link.open()
    bench.drive(load_phase(bench.rate))
    time.sleep(0.5)  # the procedure evaluates the phase: a hold, never a counter trip
    bench.drive(load_phase(bench.rate, -2000.0))
    bench.close()
    codec = link.codec()
    modes = [codec.decode(m).mode for m in link.sink.sent()]
    runs = [(m, len(list(g))) for m, g in itertools.groupby(modes)]
    pause = [i for i, (m, n) in enumerate(runs) if m == Mode.HOLD and n >= 10]
    assert any(0 < i < len(runs) - 1 for i in pause), runs  # between the two phases
    assert runs[-1][0] == Mode.HOLD, runs  # and the session ends in it
    assert link.emulator is not None
    link.emulator.wait_for("released: the link fell silent in hold", 10.0)
    assert link.emulator.trips() == []
