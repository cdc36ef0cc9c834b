"""Fixtures of the calibration tests: the calibration rig (also at a low sample rate for speed),
its virtual truth (also with a fast-fading residual offset) and a private copy of calibration/."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from rigdaq.config.calrig import CalibrationRig, load_calibration_rig
from rigdaq.config.truth import CalSimTruth, load_calsim

ROOT = Path(__file__).resolve().parents[2]
CALRIG = ROOT / "rigs" / "calibration.yaml"


@pytest.fixture(scope="session")
def calrig() -> CalibrationRig:
    return load_calibration_rig(CALRIG)


@pytest.fixture(scope="session")
def fast_calrig(calrig: CalibrationRig) -> CalibrationRig:
    """The calibration rig sampled at 50 Hz (same procedure, a quarter of the frames)."""
    return replace(calrig, can=replace(calrig.can, sample_rate=50.0))


@pytest.fixture(scope="session")
def truth(calrig: CalibrationRig) -> CalSimTruth:
    assert calrig.simulation is not None
    return load_calsim(calrig.simulation)


@pytest.fixture(scope="session")
def fast_truth(truth: CalSimTruth) -> CalSimTruth:
    """Residual offset fading in 3 cycles: one shakedown batch is enough."""
    return replace(truth, offset_decay_cycles=3.0)


@pytest.fixture
def cal_dir(tmp_path: Path) -> Path:
    """A private copy of the repository's calibration/ (tests never write the real one)."""
    d = tmp_path / "calibration"
    shutil.copytree(ROOT / "calibration", d)
    return d
