"""rigdaq process: the same calibration reproduces the live file; another changes only what
depends on it."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from rigdaq.config import Rig
from rigdaq.errors import RecordingError
from rigdaq.record.hdf5_read import read_run_file
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.message_runs import FrameNumbers, MessageRun
from rigdaq.record.process import process_run
from rigdaq.record.run import RunDir

from .conftest import record_live


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    if a.dtype.names:
        return all(_equal(a[k], b[k]) for k in a.dtype.names)
    if a.dtype.kind == "f":
        return bool(np.array_equal(a, b, equal_nan=True))
    return bool(np.array_equal(a, b))


def test_same_calibration_reproduces_the_live_file(live_run: RunDir) -> None:
    res = process_run(live_run.path)
    assert res.path.parent == live_run.path / "processed" and not res.truncated_source
    live, again = read_run_file(live_run.hdf5), read_run_file(res.path)
    assert set(live) == set(again)
    different = [k for k in live if not _equal(live[k], again[k])]
    assert different == []
    assert live["time"].shape == (3000,) and res.rows == 3000
    with h5py.File(live_run.hdf5) as f:
        tare = f["tare"][()]
        assert tare["applies_from"][0] > tare["sample_stop"][0]
        # offset = mean un-zeroed force over the window, subtracted from applies_from on
        s = f["sample"][()]
        win = (s >= tare["sample_start"][0]) & (s < tare["sample_stop"][0])
        raw, tared = f["cells/L4/force_raw"][()], f["cells/L4/force"][()]
        k = f.attrs["cells"].split(",").index("L4")
        off = tare["offsets"][0][k]
        np.testing.assert_allclose(np.mean(raw[win]), off, rtol=1e-12)
        after = s >= tare["applies_from"][0]
        np.testing.assert_array_equal(tared[after], raw[after] - off)
        np.testing.assert_array_equal(tared[~after], raw[~after])
        assert f["steps"]["name"].tolist() == [b"tare", b"signal 3"]


def test_another_calibration_changes_only_what_depends_on_it(
    rig: Rig, live_run: RunDir, tmp_path: Path
) -> None:
    cal = tmp_path / "calibration"
    shutil.copytree(rig.calibration_dir, cal)
    doc = yaml.safe_load((cal / "L4.yaml").read_text())
    doc["youngs_modulus"] = 2.5e11
    (cal / "L4.yaml").write_text(yaml.safe_dump(doc))
    res = process_run(live_run.path, cal)
    live, new = read_run_file(live_run.hdf5), read_run_file(res.path)
    changed = {k for k in live if not _equal(live[k], new[k])}
    expected = {
        "cells/L4/force",
        "cells/L4/force_raw",
        "loads/front",
        "hangers",
        "loadcell_spring_force",
        "tare",
    }
    assert changed == expected
    with h5py.File(res.path) as f:
        assert f["meta/calibration/L4"].attrs["yaml"] == (cal / "L4.yaml").read_text()
        assert f["meta/processing"].attrs["calibration_dir"] == str(cal)
    ratio = new["cells/L4/force_raw"] / live["cells/L4/force_raw"]
    e_old = rig.calibrations["L4"].youngs_modulus
    np.testing.assert_allclose(ratio, 2.5e11 / e_old, rtol=1e-12)
    # rear loads do not involve L4 (front cell)
    np.testing.assert_array_equal(new["loads/rear"], live["loads/rear"])


def test_process_after_losing_the_hdf5(rig: Rig, tmp_path: Path) -> None:
    rd = record_live(rig, tmp_path, samples=800, tare_block=5)
    reference = read_run_file(rd.hdf5)
    rd.hdf5.rename(tmp_path / "kept.h5")
    res = process_run(rd.path)
    assert res.path == rd.hdf5
    again = read_run_file(rd.hdf5)
    assert all(_equal(reference[k], again[k]) for k in reference)


def test_not_a_run(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="not a run directory"):
        process_run(tmp_path)


def test_sent_frames_are_numbered_never_decoded(
    live_run: RunDir, monkeypatch: pytest.MonkeyPatch
) -> None:
    """process decodes the received frames only; the sent ones are checked for sequence gaps
    from their MCAP sequence numbers (MessageRun.frame_numbers), every one of them counted."""
    decoded: list[str] = []
    frames = MessageRun.frames

    def spy(run: MessageRun) -> object:
        decoded.append(run.channel.topic)
        return frames(run)

    numbers = [r for r in McapRunReader(live_run.mcap).can_runs(decode=()) if r.direction == "tx"]
    sent = sum(len(r.sequence) for r in numbers)
    assert sent > 0 and all(isinstance(r, FrameNumbers) for r in numbers)
    tx = [r for r in McapRunReader(live_run.mcap).frame_runs(("tx",))]
    assert sent == sum(len(r.frames) for r in tx)
    np.testing.assert_array_equal(
        np.concatenate([r.sequence for r in numbers]), np.concatenate([r.sequence for r in tx])
    )
    monkeypatch.setattr(MessageRun, "frames", spy)
    res = process_run(live_run.path)
    assert set(decoded) == {"/can/rig/rx"}
    assert not res.losses.gaps
