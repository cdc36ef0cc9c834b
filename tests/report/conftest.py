"""Shared by the report tests and the CLI tests: one virtual-rig recording per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.sequence.drivers import SteppedDriver
from rigdaq.sequence.runner import Runner

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
SEQUENCE = """\
rigdaq: sequence/1
name: report-test
description: "tare, then the short modified signal 1"
steps:
  - tare: {duration: 1 s}
  - signal: {name: 1m-short}
"""


def record_once(base: Path, channel: str) -> Path:
    """A virtual-rig run of SEQUENCE under ``base`` (reused if it was made already)."""
    runs = base / "recordings"
    done = sorted(runs.glob("*/run.h5")) if runs.is_dir() else []
    if done:
        return done[0].parent
    base.mkdir(parents=True, exist_ok=True)
    seq_path = base / "sequence.yaml"
    seq_path.write_text(SEQUENCE)
    rig = load_rig(RIG)
    driver = SteppedDriver(rig, channel=channel)
    try:
        result = Runner(rig, load_sequence(seq_path), driver, root=runs).run()
    finally:
        driver.close()
    assert result.status == "success", result.reason
    return result.run.path


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record_once(tmp_path_factory.getbasetemp() / "report-run", "rigdaq-test-reports")
