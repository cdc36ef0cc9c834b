"""Shared by the report tests and the CLI tests: one virtual-rig recording per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from ..virtual_run import record_virtual_run

ROOT = Path(__file__).resolve().parents[2]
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
    return record_virtual_run(base, SEQUENCE, channel, root=runs)


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record_once(tmp_path_factory.getbasetemp() / "report-run", "rigdaq-test-reports")
