"""Runs as documents: the runner publishes one frozen Data record per poll (frames, samples,
their conversion, link health) and emits typed, frozen documents to its subscribers, in order;
the recording writes both (read back from the MCAP and the HDF5), the limits and the progress
display take theirs, and whatever a subscriber raises, every subscriber still gets the run's
stop record."""

import dataclasses
import itertools
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from rigdaq.bus.setpoint import MODE_HOLD, MODE_RUN, MODE_STOP
from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.record.mcap_reader import McapRunReader, read_events
from rigdaq.record.run import run_info
from rigdaq.sequence import records as R
from rigdaq.sequence.runner import Runner
from rigdaq.sim.drivers import SteppedDriver

ROOT = Path(__file__).resolve().parents[2]
_channels = itertools.count()
STEPS = [
    {"tare": {"duration": "0.5 s"}},
    {"ramp": {"position": "-20 mm", "duration": "1 s"}},
    {"ramp": {"position": "0 mm", "duration": "1 s"}},
]


@pytest.fixture
def rig():
    return load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")


def sequence(tmp_path):
    p = tmp_path / "seq.yaml"
    p.write_text(yaml.safe_dump({"rigdaq": "sequence/1", "name": "docs", "steps": STEPS}))
    return load_sequence(p)


class Seen(R.Subscriber):
    """Every document and data record, in order."""

    def __init__(self):
        self.seen = []

    def document(self, doc):
        self.seen.append(doc)

    def data(self, rec):
        self.seen.append(rec)


class Broken(R.Subscriber):
    """A display with a bug: raises in step 1."""

    def document(self, doc):
        if isinstance(doc, R.Progress) and doc.step.index == 1 and doc.step_time > 0.5:
            raise ZeroDivisionError("a bug in a display")


def run(rig, tmp_path, *subscribers, progress=None):
    seen = Seen()
    driver = SteppedDriver(rig, channel=f"test-records-{next(_channels)}")
    try:
        runner = Runner(
            rig,
            sequence(tmp_path),
            driver,
            root=tmp_path / "rec",
            progress=progress,
            subscribers=[seen, *subscribers],
        )
        try:
            result = runner.run()
        except ZeroDivisionError:
            result = None
    finally:
        driver.close()
    return result, seen.seen


def kinds(seen, *types):
    return [type(r).__name__ for r in seen if not types or isinstance(r, types)]


def test_a_run_is_one_closed_stream_of_frozen_records(rig, tmp_path):
    r, seen = run(rig, tmp_path)
    assert r.status == "success"
    assert isinstance(seen[0], R.RunStart) and seen[0].steps == 3 and seen[0].run_id == r.run.id
    assert isinstance(seen[-1], R.RunStop) and seen[-1].exit_status == "success"
    assert seen[-1].steps_done == 3
    steps = kinds(seen, R.StepStart, R.StepEnd, R.Tare)
    assert steps == ["StepStart", "Tare", "StepEnd"] + ["StepStart", "StepEnd"] * 2
    tare = next(x for x in seen if isinstance(x, R.Tare))
    assert 0 <= tare.start < tare.stop <= 250  # the tare's samples, less its settling fifth
    ends = [x for x in seen if isinstance(x, R.StepEnd)]
    assert [e.status for e in ends] == ["done"] * 3 and ends[-1].cycles_total == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        seen[-1].exit_status = "abort"
    # the recording subscribed: the same story in the MCAP, as rigdaq info reads it
    ev = [e["kind"] for e in read_events(r.run.mcap)]
    assert ev.count("step_start") == 3 and ev.count("tare") == 1 and ev[-1] == "stop"
    assert run_info(r.run.path).exit_status == "success"


def test_one_data_record_per_poll_is_what_the_files_hold(rig, tmp_path):
    r, seen = run(rig, tmp_path)
    data = [x for x in seen if isinstance(x, R.Data)]
    assert len(data) >= 25  # 2.5 s in 0.1 s chunks, then the final polls
    with pytest.raises(dataclasses.FrozenInstanceError):
        data[0].converted = None
    full = [d for d in data if len(d)]
    assert all(len(d.converted) == len(d) == len(d.t) == len(d.commanded) for d in full)
    assert all(np.array_equal(d.converted.sample, d.samples.sample) for d in full)
    assert all(d.health["samples_lost"] == 0 for d in data)
    # the samples of the records, converted once, are the HDF5's rows, in order
    sample = np.concatenate([d.samples.sample for d in full])
    disp = np.concatenate([d.converted.displacement for d in full])
    force = np.concatenate([d.converted.cell("L4") for d in full])
    with h5py.File(r.run.hdf5) as f:
        np.testing.assert_array_equal(f["sample"][:], sample)
        np.testing.assert_array_equal(f["displacement"][:], disp)
        np.testing.assert_array_equal(f["cells/L4/force"][:], force)
    # and their frames are the MCAP's, received and sent
    rx = sum(len(d.received["rig"]) for d in data if "rig" in d.received)
    tx = sum(len(d.sent) for d in data)
    counts: dict[str, int] = {}
    for f in McapRunReader(r.run.mcap).frame_runs(("rx", "tx")):
        counts[f.topic] = counts.get(f.topic, 0) + len(f.frames)
    assert counts == {"/can/rig/rx": rx, "/can/rig/tx": tx} and rx > 0 and tx > 0
    # a tare is a document with its offsets, subtracted from the conversion after it only
    tare = next(x for x in seen if isinstance(x, R.Tare))
    assert tare.cells == rig.cells and np.all(np.abs(tare.offsets) > 0)
    at = seen.index(tare)
    before = next(d for d in reversed(seen[:at]) if isinstance(d, R.Data) and len(d))
    later = next(d for d in seen[at:] if isinstance(d, R.Data) and len(d))
    assert later.samples.sample[0] == tare.applies_from
    np.testing.assert_array_equal(before.converted.force, before.converted.force_raw)
    c = later.converted
    np.testing.assert_allclose(c.force, c.force_raw - np.array(tare.offsets))
    # the ramp-down's polls are data of the STOP mode only after a stop: none here
    assert {d.mode for d in data} <= {MODE_RUN, MODE_HOLD}


def test_a_limit_is_a_record_then_ramp_down_abort_and_stop(rig, tmp_path):
    tight = replace(rig, limits=replace(rig.limits, actuator_force=(-5000.0, 5000.0)))
    r, seen = run(tight, tmp_path)
    assert r.status == "abort"
    breaches = [x for x in seen if isinstance(x, R.LimitBreach)]
    assert [(b.limit, b.action) for b in breaches][:2] == [
        ("actuator force warning", "indicate"),
        ("actuator force", "stop"),
    ]
    assert {b.channel for b in breaches[:2]} == {"actuator_force"}
    assert breaches[1].value < -5000 < breaches[0].value < -4500
    tail = kinds(seen, R.LimitBreach, R.StepEnd, R.RunAbort, R.RampDown, R.RunStop)
    assert tail[-4:] == ["StepEnd", "RunAbort", "RampDown", "RunStop"]
    stop = seen[-1]
    assert stop.exit_status == "abort" and "actuator force" in stop.reason
    info = run_info(r.run.path)
    assert info.exit_status == "abort" and "actuator force" in info.stop_reason
    limits = [e["data"]["limit"] for e in read_events(r.run.mcap) if e["kind"] == "limit"]
    assert limits[:2] == ["actuator force warning", "actuator force"]
    # the ramp-down is data too (recorded), of the STOP mode, after the RampDown document
    ramp = seen.index(next(x for x in seen if isinstance(x, R.RampDown)))
    modes = [x.mode for x in seen[ramp:] if isinstance(x, R.Data)]
    assert modes and set(modes) == {MODE_STOP}


def test_a_subscriber_that_raises_still_gets_the_stop_record_and_the_files_finish(rig, tmp_path):
    r, seen = run(rig, tmp_path, Broken())
    assert r is None  # the bug is raised again once the files are finished
    assert isinstance(seen[-1], R.RunStop) and seen[-1].exit_status == "fail"
    assert "ZeroDivisionError" in seen[-1].reason
    assert any(isinstance(x, R.RampDown) for x in seen)
    (path,) = (p for p in (tmp_path / "rec").iterdir() if p.is_dir())
    info = run_info(path)
    assert info.exit_status == "fail" and [s["status"] for s in info.steps] == ["done", "failed"]


def test_the_progress_display_is_a_subscriber_of_progress_records(rig, tmp_path):
    shown = []
    r, seen = run(rig, tmp_path, progress=shown.append)
    assert r.status == "success"
    assert shown == [x for x in seen if isinstance(x, R.Progress)] and len(shown) >= 20
    assert shown[-1].run_time == pytest.approx(shown[-1].run_duration)
    assert {p.step.index for p in shown} == {0, 1, 2}
