"""Fitted 6clc matrices (``matrix6/1`` files written by ``rigdaq calibrate --six-axis``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rigdaq.config._reader import load_yaml
from rigdaq.errors import ConfigError

MATRIX_SCHEMA = "matrix6/1"


def load_matrix(path: str | Path) -> NDArray[np.float64]:
    """Read a ``matrix6/1`` file's 6x6 matrix (loads = matrix @ cells, Eq A.5's place)."""
    p = Path(path)
    data = load_yaml(p)
    if not isinstance(data, dict) or data.get("rigdaq") != MATRIX_SCHEMA:
        raise ConfigError(
            p,
            "rigdaq",
            None if not isinstance(data, dict) else data.get("rigdaq"),
            f"the schema tag {MATRIX_SCHEMA!r}",
        )
    try:
        m = np.asarray(data.get("matrix"), dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(p, "matrix", data.get("matrix"), "6 rows of 6 numbers") from None
    if m.shape != (6, 6) or not np.all(np.isfinite(m)):
        raise ConfigError(p, "matrix", m.shape, "6 rows of 6 finite numbers")
    return m
