"""Fixtures of the campaign tests: a PostgreSQL server for the session and one virtual-rig run
(a fit needs a real spring's loops; the synthetic frames are a plain sine)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from ..catalog.services import postgres_server
from ..virtual_run import record_virtual_run

ROOT = Path(__file__).resolve().parents[2]
SEQUENCE = """\
rigdaq: sequence/1
name: campaign-fit
steps:
  - tare: {duration: 1 s}
  - signal: {name: 1m-short}
"""


@pytest.fixture(scope="session")
def pg_admin() -> Iterator[str]:
    with postgres_server() as url:
        yield url


@pytest.fixture(scope="session")
def virtual_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A virtual-rig run of the short modified signal 1 (copy it before writing into it)."""
    base = tmp_path_factory.mktemp("campaign-virtual")
    return record_virtual_run(base, SEQUENCE, "rigdaq-test-campaign")
