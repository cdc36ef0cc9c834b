"""Fixtures of the configuration tests: a copy of the shipped files to break."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def lab(tmp_path: Path) -> Path:
    """A copy of rigs/, calibration/ and springs/ to break."""
    for d in ("rigs", "calibration", "springs"):
        shutil.copytree(ROOT / d, tmp_path / d)
    return tmp_path


def edit(path: Path, change: Callable[[Any], None]) -> Path:
    """``path``'s YAML loaded, changed in place by ``change`` and written back."""
    data = yaml.safe_load(path.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
