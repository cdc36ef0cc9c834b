"""The real-time driver on the virtual bus: a stalled runner freezes the counter and the actuator
trips; runs end in hold, every setpoint is recorded as tx; whatever is raised, a stop record."""

import itertools
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from rigdaq.bus.link import LINK_TIMEOUT
from rigdaq.bus.setpoint import MODE_RUN, SetpointCodec
from rigdaq.canmodel.frames import Frames
from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.run import run_info
from rigdaq.sequence.runner import Runner
from rigdaq.sim.drivers import SteppedDriver, realtime_driver

from ..contract import HOST_SCALE, rig_file

ROOT = Path(__file__).resolve().parents[2]
_channels = itertools.count()
STEPS = [
    {"tare": {"duration": "0.5 s"}},
    {"ramp": {"position": "-10 mm", "duration": "1 s"}},
    {"ramp": {"position": "0 mm", "duration": "1 s"}},
]


@pytest.fixture
def rig():
    return load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")


def sequence(tmp_path, steps=STEPS):
    p = tmp_path / "seq.yaml"
    p.write_text(yaml.safe_dump({"rigdaq": "sequence/1", "name": "rt", "steps": steps}))
    return load_sequence(p)


def realtime(tmp_path):
    """The real-time virtual rig with its watchdogs, and the driver's link timeout, 10 times
    the real ones (tests/contract.py, HOST_SCALE: the runner of a loaded test machine is held
    off past the real ones now and then; a fresh clone's host run once went 0.6 s without a
    sample against the 0.5 s link timeout. Their real values are tested above, in the vcan0
    contract suite, and measured in bench/)."""
    rig = load_rig(rig_file(tmp_path, "virtual", "rigdaq", watchdog_scale=HOST_SCALE))
    return rig, realtime_driver(
        rig, channel=f"test-rt-{next(_channels)}", link_timeout=LINK_TIMEOUT * HOST_SCALE
    )


def last_displacement(run):
    """The actuator's last measured position [m] (its ACTUATOR_FB frames, in the run file)."""
    with h5py.File(run.hdf5) as f:
        return float(f["displacement"][-1])


def decode(codec, frames):
    sp = [codec.decode(m) for m in frames]
    return np.array([m.timestamp for m in frames]), np.array([s.counter for s in sp]), sp


def test_a_stalled_runner_freezes_the_counter_and_the_actuator_trips(tmp_path):
    # the real counter timeout (100 ms); the heartbeat's 10x, so that a rig process held off
    # on a loaded test machine cannot trip it first
    rig = load_rig(rig_file(tmp_path, "virtual", "rigdaq", heartbeat_scale=10.0))
    driver = realtime_driver(rig, channel=f"test-rt-{next(_channels)}")
    try:
        codec = SetpointCodec(driver.config.bus(driver.config.setpoint.bus).dbc)
        sent = []
        for _ in range(10):  # 1 s of run-mode values, as the runner sends them
            driver.advance(np.full(50, -0.001), MODE_RUN)
            sent += driver.sent()
        stalled_at = time.time()
        time.sleep(0.6)  # the runner stalls
        sent += driver.sent()
        servo = driver.twin.servo
        assert servo.tripped and servo.last_trip_reason == "counter", driver.twin.lines
    finally:
        driver.close()
    t, counter, sp = decode(codec, sent)
    new = np.flatnonzero(np.diff(counter) != 0) + 1
    last_new = t[new[-1]]
    # frozen after at most 80 ms of values (40 at 500 Hz), sent as fast as the sender runs
    assert np.count_nonzero(t[new] > stalled_at) <= 40
    assert last_new - stalled_at < 0.5
    after = t > last_new
    assert after.sum() > 100  # frames (a live heartbeat) go on with the counter frozen
    beats = np.array([s.heartbeat for s in sp])[after]
    assert np.all(np.diff(beats) % 256 == 1)


def test_a_run_ends_in_hold_with_every_setpoint_recorded_as_tx(tmp_path):
    rig, driver = realtime(tmp_path)
    try:
        r = Runner(rig, sequence(tmp_path), driver, root=tmp_path / "rec").run()
        servo = driver.twin.servo
    finally:
        driver.close()
    assert r.status == "success", r.reason
    # the emulated actuator saw the link fall silent in hold: released, never tripped
    assert servo.trips == 0 and servo.released, driver.twin.lines
    reader = McapRunReader(r.run.mcap)
    tx = Frames.concatenate(f.frames for f in reader.frame_runs(("tx",)))
    rx = Frames.concatenate(f.frames for f in reader.frame_runs(("rx",)))
    assert np.all(tx.id == 0x050)
    # the whole run went out at 500 Hz and every frame the acquisition saw was recorded as tx
    assert len(tx) > 0.9 * 2.5 * 500
    sp_rx = rx.t_ns[rx.id == 0x050]
    assert len(tx) >= len(sp_rx) - 10  # the last hold frames may follow the final poll
    info = run_info(r.run.path)
    assert info.exit_status == "success"


def test_ctrl_c_ramps_down_and_ends_in_hold_without_a_trip(tmp_path):
    def interrupt(p):
        if p.step.kind == "ramp" and p.step_time > 0.5:
            raise KeyboardInterrupt

    rig, driver = realtime(tmp_path)
    try:
        r = Runner(rig, sequence(tmp_path), driver, root=tmp_path / "rec", progress=interrupt)
        result = r.run()
        servo = driver.twin.servo
    finally:
        driver.close()
    assert result.status == "abort" and result.reason == "interrupted (Ctrl-C)"
    assert servo.trips == 0 and servo.released, driver.twin.lines
    assert abs(last_displacement(result.run)) < 1e-3  # ramped back to the start position
    info = run_info(result.run.path)
    assert info.exit_status == "abort" and "Ctrl-C" in info.stop_reason


def test_an_unexpected_exception_still_ramps_down_writes_the_stop_record_and_finishes(
    rig, tmp_path
):
    def broken(p):
        if p.step.kind == "ramp" and p.step_time > 0.5:
            raise ZeroDivisionError("a bug in a progress display")

    driver = SteppedDriver(rig, channel=f"test-rt-{next(_channels)}")
    try:
        runner = Runner(rig, sequence(tmp_path), driver, root=tmp_path / "rec", progress=broken)
        with pytest.raises(ZeroDivisionError):
            runner.run()
        position = driver.sim.servo.position
    finally:
        driver.close()
    (run,) = (tmp_path / "rec").iterdir()
    assert (run / "run.mcap").is_file() and (run / "run.h5").is_file()
    info = run_info(run)
    assert info.exit_status == "fail" and "ZeroDivisionError" in info.stop_reason
    assert abs(position) < 1e-3
    assert [s["status"] for s in info.steps] == ["done", "failed"]
