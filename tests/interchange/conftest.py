"""The interchange tests run on the session's virtual-rig recording (tests/report/conftest.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ..report.conftest import record_once


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished virtual-rig run (tare, then signal 1m-short) with its run.h5."""
    return record_once(tmp_path_factory.getbasetemp() / "report-run", "rigdaq-test-interchange")
