"""Shared fixtures of the virtual-rig tests: rig files, truths, private virtual channels."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from rigdaq.config.rig import Rig, load_rig
from rigdaq.config.truth import SimTruth, load_truth

ROOT = Path(__file__).resolve().parents[2]
RIG_FILE = ROOT / "rigs" / "multileaf-spring-only.yaml"
DBC = ROOT / "rigs" / "rigdaq.dbc"
_ids = itertools.count()


@pytest.fixture(scope="session")
def rig() -> Rig:
    return load_rig(RIG_FILE)


@pytest.fixture(scope="session")
def truth() -> SimTruth:
    return load_truth(ROOT / "rigs" / "sim" / "multileaf.sim.yaml")


@pytest.fixture
def channel(request: pytest.FixtureRequest) -> str:
    """A virtual channel no other test uses (virtual channels are process-wide)."""
    return f"sim-{request.node.name}-{next(_ids)}"
