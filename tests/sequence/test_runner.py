"""The runner on the virtual rig: a full run, each live limit stopping safely with the data
kept, Ctrl-C, resume, reprocessing equality, and kill -9 then recover."""

import itertools
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.record.mcap_reader import read_events
from rigdaq.record.process import process_run
from rigdaq.record.run import run_info
from rigdaq.sequence.runner import Runner
from rigdaq.sim.drivers import SteppedDriver
from rigdaq.sim.faults import RandomDrops

ROOT = Path(__file__).resolve().parents[2]
_channels = itertools.count()

SHORT = [
    {"tare": {"duration": "0.5 s"}},
    {"ramp": {"position": "-30 mm", "duration": "3 s"}},
    {"hold": {"position": "-30 mm", "duration": "1 s", "ramp": "0.5 s"}},
    {"ramp": {"position": "0 mm", "duration": "3 s"}},
    {"dwell": {"duration": "0.5 s"}},
]


@pytest.fixture
def rig():
    return load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")


def with_limits(rig, **changes):
    return replace(rig, limits=replace(rig.limits, **changes))


def sequence(tmp_path, steps=SHORT, name="short"):
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump({"rigdaq": "sequence/1", "name": name, "steps": steps}))
    return load_sequence(p)


def run(rig, seq, root, *, faults=(), progress=None, resume=None, **kw):
    driver = SteppedDriver(rig, channel=f"test-runner-{next(_channels)}", faults=faults)
    try:
        runner = Runner(rig, seq, driver, root=root, progress=progress, resume=resume, **kw)
        return runner.run(), driver
    finally:
        driver.close()


def events(result, kind):
    return [e for e in read_events(result.run.mcap) if e["kind"] == kind]


def test_full_run_is_recorded(rig, tmp_path):
    r, _ = run(rig, sequence(tmp_path), tmp_path / "rec")
    assert r.status == "success" and r.reason == ""
    assert r.steps_done == [0, 1, 2, 3, 4]
    assert (r.run.path / "run.mcap").is_file() and (r.run.path / "run.h5").is_file()
    assert not list(r.run.path.glob("*.partial"))
    with h5py.File(r.run.hdf5) as f:
        n = f["time"].shape[0]
        assert n == r.samples > 0.9 * 8.5 * 500
        x = f["displacement"][:]
        assert x.min() == pytest.approx(-0.030, abs=1e-3)
        assert f["displacement"].attrs["units"] == "m"
        steps = f["steps"][:]
        assert [s["status"] for s in steps] == [b"done"] * 5
        # steps are placed on /time by their sample numbers, back to back
        t = f["time"][:]
        assert steps["start"][0] == 0.0 and steps["end"][-1] == pytest.approx(t[-1])
        np.testing.assert_allclose(steps["start"][1:], steps["end"][:-1] + 1 / 500.0)
        ramp = (t >= steps["start"][1]) & (t <= steps["end"][1])
        assert f["displacement"][:][ramp].min() < -0.025  # the ramp to -30 mm is in its step
    assert len(events(r, "tare")) == 1
    assert r.link_health["samples_lost"] == 0


def test_limit_refused_before_any_motion(rig, tmp_path):
    from rigdaq.errors import SignalError

    tight = with_limits(rig, stroke=(-0.02, 0.002))
    with pytest.raises(SignalError, match=r"stroke minimum .*\(step 1: ramp to -30 mm\)"):
        run(tight, sequence(tmp_path), tmp_path / "rec")
    assert not (tmp_path / "rec").exists() or not any((tmp_path / "rec").iterdir())


def _aborted(r, fragment):
    assert r.status == "abort", r
    assert fragment in r.reason
    assert r.run.mcap.is_file() and r.run.hdf5.is_file()  # data kept, files finished
    abort = events(r, "abort")
    assert abort and fragment in abort[0]["data"]["reason"]
    ramp = events(r, "ramp_down")
    assert ramp, "a stop ramps the setpoint back to the start position"
    with h5py.File(r.run.hdf5) as f:
        x = f["displacement"][:]
        assert f["time"].shape[0] > 0
        assert abs(x[-1]) < 1e-3  # back at rest
        statuses = [s["status"] for s in f["steps"][:]]
        assert b"aborted" in statuses


def test_actuator_force_limit_stops_with_ramp_down(rig, tmp_path):
    r, _ = run(with_limits(rig, actuator_force=(-20e3, 2e3)), sequence(tmp_path), tmp_path / "rec")
    _aborted(r, "actuator force (stop)")
    stop = [b for b in r.breaches if b["limit"] == "actuator force"]
    assert stop and stop[0]["channel"] == "actuator_force" and stop[0]["value"] < -20e3


def test_cell_force_limit_stops(rig, tmp_path):
    r, _ = run(with_limits(rig, cell_force=4e3), sequence(tmp_path), tmp_path / "rec")
    _aborted(r, "(stop)")
    assert any(b["limit"].startswith("cell L") for b in r.breaches if b["action"] == "stop")


def test_tracking_error_holds_then_stops(rig, tmp_path):
    r, _ = run(
        with_limits(rig, tracking_error=1e-4),
        sequence(tmp_path),
        tmp_path / "rec",
        hold_timeout=0.5,
    )
    _aborted(r, "hold did not clear")
    assert any(b["limit"] == "tracking error" and b["action"] == "hold" for b in r.breaches)


def test_interlock_stops(rig, tmp_path):
    box = {}

    def opener(p):
        if p.step.index == 1 and p.step_time > 1.0:
            box["driver"].sim.servo.set_interlock(True)

    d = SteppedDriver(rig, channel=f"test-runner-{next(_channels)}")
    box["driver"] = d
    try:
        r = Runner(rig, sequence(tmp_path), d, root=tmp_path / "rec", progress=opener).run()
    finally:
        d.close()
    assert r.status == "abort" and "interlock (stop)" in r.reason


def test_link_loss_stops(rig, tmp_path):
    drops = RandomDrops(probability=0.2, start=1500, samples=10_000)
    r, _ = run(rig, sequence(tmp_path), tmp_path / "rec", faults=[drops])
    assert r.status == "abort" and "link loss (stop)" in r.reason
    assert r.link_health["samples_incomplete"] > 0


def test_ctrl_c_stops_safely_and_resume_continues(rig, tmp_path):
    def interrupt(p):
        if p.step.index == 2:
            raise KeyboardInterrupt

    seq = sequence(tmp_path, [*SHORT, {"signal": {"name": "sine-0.5"}}])
    r, _ = run(rig, seq, tmp_path / "rec", progress=interrupt)
    assert r.status == "abort" and r.reason == "interrupted (Ctrl-C)"
    assert r.steps_done == [0, 1]
    # step 2 (the hold at -30 mm) does not start at rest, so resuming there is refused
    from rigdaq.errors import RigdaqError

    with pytest.raises(RigdaqError, match="does not start at rest"):
        run(rig, seq, tmp_path / "rec", resume=r.run.path)

    def interrupt_later(p):
        if p.step.kind == "signal" and p.step_time > 2:
            raise KeyboardInterrupt

    r1, _ = run(rig, seq, tmp_path / "rec", progress=interrupt_later)
    assert r1.steps_done == [0, 1, 2, 3, 4, 5]  # stopped in step 6, the signal
    r2, _ = run(rig, seq, tmp_path / "rec", resume=r1.run.path)
    assert r2.status == "success" and r2.resumed_from == r1.run.id
    assert r2.steps_done == [6, 7]  # numbering continues
    from rigdaq.sequence.plan import build_plan, signal_cycles

    sine = build_plan(seq, 500.0)[6]
    assert sine.kind == "signal" and signal_cycles(sine) >= 10  # 10 cycles plus the tapers'
    assert r2.cycles == pytest.approx(signal_cycles(sine))  # counted once across the resume
    assert r2.run.path != r1.run.path  # runs never overwrite each other
    assert events(r2, "resume")[0]["data"]["step"] == 6


def test_zero_drift_measured_and_stored(rig, tmp_path):
    seq = sequence(tmp_path, [{"tare": {"duration": "1 s"}}, {"signal": {"name": "sine-0.5"}}])
    r, _ = run(rig, seq, tmp_path / "rec")
    assert r.status == "success"
    (drift,) = r.zero_drift
    assert drift["signal"] == "sine-0.5"
    assert set(drift["drift"]) == set(rig.cells)
    assert drift["max_abs"] < 5.0  # N: bridge noise only on the virtual rig
    assert events(r, "zero_drift")[0]["data"]["drift"] == drift["drift"]
    with h5py.File(r.run.hdf5) as f:
        (row,) = f["zero_drift"][:]
        assert row["signal"] == b"sine-0.5"
        assert row["drift"][rig.cells.index("L4")] == pytest.approx(drift["drift"]["L4"])


def test_reprocessing_reproduces_the_live_file(rig, tmp_path):
    r, _ = run(rig, sequence(tmp_path), tmp_path / "rec")
    res = process_run(r.run.path)
    with h5py.File(r.run.hdf5) as live, h5py.File(res.path) as again:
        for name in (
            "time",
            "displacement",
            "actuator_force",
            "loadcell_spring_force",
            "hangers",
            "loads/front",
            "loads/rear",
            "cells/L4/force",
            "cells/L13/force_raw",
        ):
            np.testing.assert_array_equal(live[name][:], again[name][:], err_msg=name)


def test_kill_9_mid_run_then_recover(tmp_path, spawn):
    rec = tmp_path / "rec"
    seq = tmp_path / "long.yaml"
    seq.write_text(
        "rigdaq: sequence/1\nname: long\nsteps:\n  - tare: {duration: 1 s}\n"
        "  - signal: {name: 3-short}\n"
    )
    child = spawn(
        [
            sys.executable,
            "-m",
            "rigdaq.cli",
            "run",
            str(seq),
            "--rig",
            str(ROOT / "rigs" / "multileaf-spring-only.yaml"),
            "--virtual",
            "--out",
            str(rec),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    deadline = time.monotonic() + 60
    partial = []
    while time.monotonic() < deadline and not partial:
        partial = list(rec.glob("*/run.mcap.partial")) if rec.exists() else []
        time.sleep(0.2)
    # kill once several chunks are on disk (a fresh checkout first compiles numba kernels)
    while time.monotonic() < deadline and partial and partial[0].stat().st_size < 500_000:
        time.sleep(0.2)
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    assert partial, "the run never started"
    run_dir = partial[0].parent
    out = subprocess.run(
        [sys.executable, "-m", "rigdaq.cli", "recover", str(run_dir)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    info = run_info(run_dir)
    assert info.state != "partial"
    with h5py.File(next(run_dir.glob("*.h5"))) as f:
        n = f["time"].shape[0]
        assert n > 500  # several seconds of samples survived
        sample = f["sample"][:]
        assert np.all(np.diff(sample) == 1)  # counters contiguous up to the last flush
    assert "lost" in out.stdout


def test_fitted_matrix_is_used_live_and_by_process(rig, tmp_path):
    import shutil

    shutil.copytree(ROOT / "rigs", tmp_path / "rigs")
    shutil.copytree(ROOT / "calibration", tmp_path / "calibration")
    geo = rig.loadcells[0].geometry.matrix
    (tmp_path / "calibration" / "6clc-front.yaml").write_text(
        yaml.safe_dump({"rigdaq": "matrix6/1", "matrix": (geo * 1.01).tolist()})
    )
    path = tmp_path / "rigs" / "multileaf-spring-only.yaml"
    data = yaml.safe_load(path.read_text())
    data["loadcells"]["front"]["matrix"] = "../calibration/6clc-front.yaml"
    path.write_text(yaml.safe_dump(data))
    fitted = load_rig(path)
    r, _ = run(fitted, sequence(tmp_path), tmp_path / "rec")
    (tmp_path / "calibration" / "6clc-front.yaml").unlink()  # process uses the recorded one
    again = process_run(r.run.path).path
    front = fitted.loadcells[0].cells
    for h5 in (r.run.hdf5, again):
        with h5py.File(h5) as f:
            cells = np.column_stack([f[f"cells/{c}/force"][:] for c in front])
            np.testing.assert_allclose(f["loads/front"][:], cells @ (geo * 1.01).T, atol=1e-6)


def test_bus_off_is_reported_then_its_loss_stops_the_run(rig, tmp_path):
    from rigdaq.sim.faults import BusOff

    r, _ = run(rig, sequence(tmp_path), tmp_path / "rec", faults=[BusOff(sample=1500)])
    assert [b["limit"] for b in r.breaches][:2] == ["bus-off", "link loss"]
    bus = r.link_health["buses"]["rig"]
    assert bus["bus_off_events"] == 1 and bus["reopen_count"] == 1  # reopened...
    assert r.link_health["samples_lost"] > 0  # ...but the samples sent meanwhile are gone
    _aborted(r, "link loss (stop)")  # so the run stops safely (the bus works again: ramp down)
