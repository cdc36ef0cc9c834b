"""rigdaq process recomputes /zero_drift with the calibration it applies (not the live copy)."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from rigdaq.config import load_rig
from rigdaq.record.mcap_reader import read_events
from rigdaq.record.process import process_run, zero_windows

from ..virtual_run import record_virtual_run

ROOT = Path(__file__).resolve().parents[2]
SEQUENCE = """\
rigdaq: sequence/1
name: zero-drift
steps:
  - tare: {duration: 1 s}
  - signal: {name: sine-0.5}
"""


@pytest.fixture(scope="module")
def runner_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("zero-drift")
    return record_virtual_run(base, SEQUENCE, "rigdaq-test-zero-drift")


def _drift(path: Path) -> np.ndarray:
    with h5py.File(path) as f:
        return np.asarray(f["zero_drift"][()]["drift"])


def test_zero_windows_are_the_runners(runner_run: Path) -> None:
    windows = zero_windows(read_events(runner_run / "run.mcap"))
    assert [(s, w) for s, w, _, _ in windows] == [("sine-0.5", "before"), ("sine-0.5", "after")]
    assert all(hi > lo for _, _, lo, hi in windows)


def test_same_calibration_gives_the_live_drift(runner_run: Path) -> None:
    res = process_run(runner_run)
    np.testing.assert_allclose(_drift(res.path), _drift(runner_run / "run.h5"), rtol=1e-9)


def test_new_calibration_recomputes_the_drift(runner_run: Path, tmp_path: Path) -> None:
    rig = load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")
    cal = tmp_path / "calibration"
    shutil.copytree(rig.calibration_dir, cal)
    doc = yaml.safe_load((cal / "L4.yaml").read_text())
    doc["youngs_modulus"] = 2.5e11
    (cal / "L4.yaml").write_text(yaml.safe_dump(doc))
    live = _drift(runner_run / "run.h5")
    new = _drift(process_run(runner_run, cal).path)
    k = rig.cells.index("L4")
    ratio = 2.5e11 / rig.calibrations["L4"].youngs_modulus
    np.testing.assert_allclose(new[:, k], live[:, k] * ratio, rtol=1e-9)
    others = [i for i in range(len(rig.cells)) if i != k]
    np.testing.assert_allclose(new[:, others], live[:, others], rtol=1e-9)
    assert new[0, k] != live[0, k]
