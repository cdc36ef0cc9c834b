"""The virtual calibration rig: setpoints applied from their timestamps, faults, residual
offset, reference saturation, and its truth file."""

from __future__ import annotations

import math
from dataclasses import replace

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config.calrig import CalibrationRig
from rigdaq.config.truth import CalSimTruth, load_calsim
from rigdaq.errors import ConfigError
from rigdaq.loadcell.bridge import strain_from_ratio
from rigdaq.sim.calbench import private_channel
from rigdaq.sim.calrig import CalibrationRigSim

RATE = 100.0


@pytest.fixture
def buses():
    ch = private_channel()
    a = can.Bus(interface="virtual", channel=ch, preserve_timestamps=True)
    b = can.Bus(interface="virtual", channel=ch, preserve_timestamps=True)
    yield a, b
    a.shutdown()
    b.shutdown()


def _sim(truth: CalSimTruth, bus: can.BusABC, calrig: CalibrationRig, **kw) -> CalibrationRigSim:
    dbc = calrig.can.bus("cal").dbc
    return CalibrationRigSim(truth, "L4", bus, dbc, RATE, start_time=1000.0, **kw)


def _send(bus: can.BusABC, calrig: CalibrationRig, values, first: int, start=1000.0) -> None:
    enc = BlockEncoder(calrig.can.bus("cal").dbc)
    n = len(values)
    k = np.arange(first, first + n)
    for m in enc.encode_frames(
        "FORCE_SETPOINT",
        {
            "force_cmd": np.asarray(values, float),
            "counter": k + 1,
            "heartbeat": (k + 1) % 256,
            "mode": 1,
        },
        timestamps=start + k / RATE,
    ):
        bus.send(m)


def _frames(bus: can.BusABC) -> Frames:
    msgs = []
    while (m := bus.recv(0.0)) is not None:
        msgs.append(m)
    return Frames.from_messages(msgs)


def test_truth_file_is_table_a3(truth: CalSimTruth) -> None:
    assert truth.cells["L2"] == (192.0e9, 0.00010754)
    assert truth.cells["L13"][0] == 211.35e9
    assert len(truth.cells) == 13
    assert math.isinf(truth.reference_full_scale)


def test_setpoint_applies_from_its_timestamp(buses, truth, calrig) -> None:
    sim_bus, host = buses
    sim = _sim(replace(truth, bridge_noise=0.0, reference_noise=0.0), sim_bus, calrig)
    # a block of setpoints for samples 0..19: zero until sample 10, then 1000 N
    _send(host, calrig, [0.0] * 10 + [1000.0] * 10, 0)
    block = sim.step(20)
    assert np.all(block.force[:10] == 0.0)
    assert block.force[10] > 0.0
    # frames stamped beyond the step wait for the next one
    _send(host, calrig, [1000.0] * 10 + [5000.0] * 10, 20)
    block = sim.step(10)  # samples 20..29: still heading for 1000 N
    assert block.force[-1] < 1001.0
    block = sim.step(10)
    assert block.force[-1] > 4000.0
    assert not sim.servo.tripped


def test_frames_carry_cell_and_reference(buses, truth, calrig) -> None:
    sim_bus, host = buses
    t = replace(truth, bridge_noise=0.0, reference_noise=0.0)
    sim = _sim(t, sim_bus, calrig)
    _send(host, calrig, [-20000.0] * 200, 0)
    sim.step(200)
    fr = _frames(host)
    dec = BlockDecoder(calrig.can.bus("cal").dbc)
    rows = dec.split(fr)
    ref = dec.decode_rows("REF_CELL", fr, rows["REF_CELL"])["force"]
    ratio = dec.decode_rows("CAL_AMP", fr, rows["CAL_AMP"])["ch_a"]
    assert rows["ACTUATOR_FB"].size == 200
    eps = strain_from_ratio(ratio, t.gauge_factor, t.poisson)
    e, a = t.cells["L4"]
    # once loaded, the cell reads the force plus its residual offset
    assert sim.offset == t.offset_initial
    np.testing.assert_allclose(eps[-1] * e * a, ref[-1] + sim.offset, atol=0.5)
    assert ref[-1] == pytest.approx(-20000.0, abs=1.0)


@pytest.mark.parametrize("fault", ["disconnected", "reversed"])
def test_faults(buses, truth, calrig, fault) -> None:
    sim_bus, host = buses
    sim = _sim(replace(truth, bridge_noise=0.0), sim_bus, calrig, fault=fault)
    _send(host, calrig, [-20000.0] * 100, 0)
    sim.step(100)
    fr = _frames(host)
    dec = BlockDecoder(calrig.can.bus("cal").dbc)
    ratio = dec.decode_rows("CAL_AMP", fr, dec.split(fr)["CAL_AMP"])["ch_a"]
    if fault == "disconnected":
        assert np.all(ratio == 0.0)
    else:
        assert ratio[-1] > 0.0  # compression reads as tension


def test_unknown_fault_and_cell(buses, truth, calrig) -> None:
    with pytest.raises(ValueError, match="unknown"):
        _sim(truth, buses[0], calrig, fault="melted")
    with pytest.raises(ConfigError):
        CalibrationRigSim(truth, "L99", buses[0], calrig.can.bus("cal").dbc, RATE)


def test_residual_offset_fades_with_cycles(buses, truth, calrig) -> None:
    sim = _sim(truth, buses[0], calrig)
    assert sim.offset == 0.0
    for f in (-20000.0, 0.0, -20000.0, 0.0):
        sim._count_cycle(f)
    assert sim.cycles == 2
    assert sim.offset == pytest.approx(
        truth.offset_initial * math.exp(-2 / truth.offset_decay_cycles)
    )


def test_reference_saturates(buses, truth, calrig) -> None:
    sim_bus, host = buses
    sim = _sim(replace(truth, reference_full_scale=10000.0), sim_bus, calrig)
    _send(host, calrig, [-20000.0] * 100, 0)
    sim.step(100)
    fr = _frames(host)
    dec = BlockDecoder(calrig.can.bus("cal").dbc)
    v = dec.decode_rows("REF_CELL", fr, dec.split(fr)["REF_CELL"])
    assert v["force"].min() == pytest.approx(-10000.0)
    assert v["overload"][-1] == 1


def test_truth_file_errors(tmp_path) -> None:
    p = tmp_path / "x.sim.yaml"
    p.write_text("rigdaq: calsim/0\n")
    with pytest.raises(ConfigError, match="schema"):
        load_calsim(p)


@settings(max_examples=30, deadline=None)
@given(cuts=st.lists(st.integers(1, 59), max_size=6, unique=True))
def test_block_size_does_not_change_the_history(truth, calrig, cuts) -> None:
    """Setpoints sent up front apply at their timestamps however the sim is stepped."""
    values = np.concatenate([np.zeros(5), np.linspace(0, -30000, 30), np.full(25, -30000.0)])
    histories = []
    for steps in ([60], np.diff([0, *sorted(cuts), 60]).tolist()):
        ch = private_channel()
        sim_bus = can.Bus(interface="virtual", channel=ch, preserve_timestamps=True)
        host = can.Bus(interface="virtual", channel=ch, preserve_timestamps=True)
        try:
            sim = _sim(replace(truth, bridge_noise=0.0, reference_noise=0.0), sim_bus, calrig)
            _send(host, calrig, values, 0)
            histories.append(np.concatenate([sim.step(n).force for n in steps]))
        finally:
            sim_bus.shutdown()
            host.shutdown()
    np.testing.assert_array_equal(histories[0], histories[1])


def _feedback(bus: can.BusABC, calrig: CalibrationRig) -> dict[str, np.ndarray]:
    fr = _frames(bus)
    dec = BlockDecoder(calrig.can.bus("cal").dbc)
    return dec.decode_rows("ACTUATOR_FB", fr, dec.split(fr)["ACTUATOR_FB"])


def test_a_frozen_counter_trips_the_actuator_and_the_feedback_says_so(buses, truth, calrig):
    sim_bus, host = buses
    sim = _sim(replace(truth, counter_timeout=0.1), sim_bus, calrig)
    _send(host, calrig, [-5000.0] * 10, 0)
    sim.step(10)
    assert _feedback(host, calrig)["tripped"].tolist() == [0] * 10
    enc = BlockEncoder(calrig.can.bus("cal").dbc)
    # 30 more frames (0.3 s) with a live heartbeat and the counter frozen at 10
    for k in range(10, 40):
        sig = {"force_cmd": [-5000.0], "counter": 10, "heartbeat": (k + 1) % 256, "mode": 1}
        (m,) = enc.encode_frames("FORCE_SETPOINT", sig, timestamps=[1000.0 + k / RATE])
        host.send(m)
    sim.step(30)
    fb = _feedback(host, calrig)
    assert sim.servo.trip_reason == "counter"
    # 100 ms after the last new value (sample 9): tripped from sample 20 on, not ready
    assert fb["tripped"].tolist() == [0] * 10 + [1] * 20
    assert fb["ready"].tolist() == [1] * 10 + [0] * 20


def test_link_faults_act_on_the_frames_it_sends(buses, truth, calrig):
    from rigdaq.sim.faults import DropFrames, Stall

    sim_bus, host = buses
    sim = _sim(truth, sim_bus, calrig, faults=[DropFrames("REF_CELL", 5, 3)])
    sim.inject(Stall(20, 4))
    sim.step(30)
    fr = _frames(host)
    rows = BlockDecoder(calrig.can.bus("cal").dbc).split(fr)
    assert rows["REF_CELL"].size == 30 - 3 - 4
    assert rows["CAL_AMP"].size == rows["ACTUATOR_FB"].size == 30 - 4
    assert sim.fault_log.dropped == {"REF_CELL": 3 + 4, "CAL_AMP": 4, "ACTUATOR_FB": 4}
    assert sim.frames_sent == len(fr)


def test_real_time_clock_runs_at_the_sample_rate(truth, calrig):
    import time

    ch = private_channel()
    rx = can.Bus(interface="virtual", channel=ch)
    sim = CalibrationRigSim(
        truth, "L4", can.Bus(interface="virtual", channel=ch), calrig.can.bus("cal").dbc, RATE
    )
    try:
        with pytest.raises(RuntimeError, match="real time"):
            sim.start()
            sim.step(1)
        time.sleep(0.5)
        assert sim.running
    finally:
        sim.close()
        rx.shutdown()
    assert not sim.running
    assert 0.3 * RATE <= sim.sample <= 1.0 * RATE  # about 0.5 s of samples, on a busy machine
    assert sim.frames_sent == 3 * sim.sample


def test_watchdog_times_from_the_truth_file(tmp_path, calrig):
    assert calrig.simulation is not None
    text = calrig.simulation.read_text().replace(
        "rate_limit: 500000.0}", "rate_limit: 500000.0, heartbeat_timeout: 0.5 s}"
    )
    p = tmp_path / "calibration.sim.yaml"
    p.write_text(text)
    t = load_calsim(p)
    assert (t.heartbeat_timeout, t.counter_timeout) == (0.5, 0.1)
