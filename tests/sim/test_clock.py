"""One sample clock and fault scheduler for both simulated rigs (sim/clock.py): the leg rig's
twin and the calibration rig run on the same code, stepped and in real time."""

from __future__ import annotations

import time

import can
import pytest

from rigdaq.config.calrig import load_calibration_rig
from rigdaq.config.truth import load_calsim
from rigdaq.sim.calrig import CalibrationRigSim
from rigdaq.sim.clock import ClockedRig
from rigdaq.sim.faults import DropFrames
from rigdaq.sim.rig import VirtualRig

from .conftest import DBC, ROOT

SHARED = ("start", "stop", "running", "inject", "inject_from_now", "fault_log", "_run_blocks")


@pytest.mark.parametrize("cls", [VirtualRig, CalibrationRigSim])
def test_both_rigs_share_the_clock_and_the_fault_scheduler(cls):
    assert issubclass(cls, ClockedRig)
    for name in SHARED:
        assert name not in vars(cls), f"{cls.__name__} re-implements {name}"


@pytest.fixture
def buses(channel):
    rig_side = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    host = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    yield rig_side, host
    rig_side.shutdown()
    host.shutdown()


def _calrig_sim(bus: can.BusABC, rate: float = 100.0) -> CalibrationRigSim:
    calrig = load_calibration_rig(ROOT / "rigs" / "calibration.yaml")
    assert calrig.simulation is not None
    truth = load_calsim(calrig.simulation)
    return CalibrationRigSim(truth, "L4", bus, calrig.can.bus("cal").dbc, rate, start_time=1.0)


def _count(bus: can.BusABC) -> dict[int, int]:
    out: dict[int, int] = {}
    while (m := bus.recv(0.0)) is not None:
        out[m.arbitration_id] = out.get(m.arbitration_id, 0) + 1
    return out


def test_faults_scheduled_from_now_count_from_the_next_sample(buses):
    rig_side, host = buses
    sim = _calrig_sim(rig_side)
    sim.step(10)
    sim.inject_from_now(lambda now: [DropFrames("CAL_AMP", now, 4)])
    sim.step(10)
    got = _count(host)
    assert sim.fault_log.dropped == {"CAL_AMP": 4}
    assert sorted(got.values()) == [16, 20, 20]  # CAL_AMP lost samples 10-13 only
    assert sim.frames_sent == 56


def test_the_real_time_clock_advances_by_the_samples_due(buses):
    rig_side, _ = buses
    sim = _calrig_sim(rig_side, rate=200.0)
    t0 = time.monotonic()
    sim.start()
    try:
        with pytest.raises(RuntimeError, match="calibration rig runs in real time"):
            sim.step(1)
        time.sleep(0.3)
        assert sim.running
    finally:
        sim.stop()
    elapsed = time.monotonic() - t0
    assert not sim.running
    assert 0 < sim.sample <= elapsed * 200.0 + 1  # never ahead of the clock
    sim.stop()  # twice is safe


def test_a_clock_without_a_rate_or_with_a_wild_drift_is_refused(buses, truth):
    with pytest.raises(ValueError, match="sample_rate must be > 0 Hz"):
        VirtualRig(truth, buses[0], dbc=DBC, sample_rate=0.0)
    with pytest.raises(ValueError, match="sample_rate must be > 0 Hz"):
        _calrig_sim(buses[0], rate=-1.0)
    with pytest.raises(ValueError, match="clock_drift"):
        ClockedRig(buses[0], 500.0, clock_drift=2e5)
