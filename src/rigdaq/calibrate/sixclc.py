"""A whole 6clc calibrated as a unit: the 6x6 matrix from cell forces to loads (beyond the
thesis, as force/torque sensor makers do), on the virtual rig.

Known loads are applied in the load cases of Kat (2012) Table A.4; the four cases excite only
four independent load directions (each is one force along one axis at one point), so the 6x6
matrix is not determined by them alone: mirrored cases are added (2m: the off-centre vertical
case mirrored in x, so that Fz, Mx and My are excited independently; 3m and 4m: the lateral
and longitudinal cases mirrored, exciting Mz apart from Fy and Fx). The true cell
forces follow Eq A.6 of a **true** geometry (the nominal one with dimension errors of rms
``geometry_error``) at **true** application points: the theoretical point of cases through the
32 mm tube (1, 2, 4 and their mirrors) moved by up to its 16 mm radius, case 3 exact (spherical
joint and yoke); each cell adds noise. The experimenter knows only the applied force and the
theoretical point (Eq A.4), which is what the matrix is fitted to.

:func:`calibrate_sixclc` fits the matrix (least squares with covariance,
:func:`rigdaq.loadcell.matrix6.fit_matrix`) on one mounting of every case, validates it on a
second, held-out mounting, and compares it with the geometric matrix of Eq A.5 (crosstalk per
channel, :func:`rigdaq.loadcell.matrix6.crosstalk`), so one can tell whether disagreements come
from the geometry or from the application points (the thesis's suspicion, App. A.2.3).
"""

from __future__ import annotations

import datetime as dt
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from rigdaq.config.matrix import MATRIX_SCHEMA, load_matrix
from rigdaq.errors import CalibrationError
from rigdaq.loadcell.matrix6 import MatrixFit, crosstalk, fit_matrix
from rigdaq.loadcell.sixaxis import CELL_ORDER, LOAD_ORDER, SixAxisGeometry

TUBE_RADIUS = 0.016  # [m] loads through the 32 mm round tube (Table A.4)


@dataclass(frozen=True)
class LoadCase:
    """A load case: unit direction of the applied force, theoretical point [m], peak [N]."""

    name: str
    direction: tuple[float, float, float]
    point: tuple[float, float, float]
    peak: float
    tube: bool  # applied through the 32 mm tube: the true point is uncertain


#: Table A.4 (cases 1-4) and the mirrored cases that make the design full rank.
LOAD_CASES = (
    LoadCase("1", (0.0, 0.0, -1.0), (0.0, 0.0, 0.085), 20e3, True),
    LoadCase("2", (0.0, 0.0, -1.0), (0.0475, 0.04, 0.085), 20e3, True),
    LoadCase("3", (0.0, 1.0, 0.0), (0.035, -0.0175, 0.115), 5e3, False),
    LoadCase("4", (-1.0, 0.0, 0.0), (0.0575, -0.0175, 0.101), 5e3, True),
    LoadCase("2m", (0.0, 0.0, -1.0), (-0.0475, 0.04, 0.085), 20e3, True),
    LoadCase("3m", (0.0, 1.0, 0.0), (-0.035, -0.0175, 0.115), 5e3, False),
    LoadCase("4m", (-1.0, 0.0, 0.0), (0.0575, 0.0175, 0.101), 5e3, True),
)


@dataclass(frozen=True)
class SixClcCalibration:
    """Result of :func:`calibrate_sixclc` (all matrices map cells (X1..Z3) to loads)."""

    fit: MatrixFit
    geometric: NDArray[np.float64]  # Eq A.5 of the nominal geometry
    true: NDArray[np.float64]  # the virtual rig's true matrix (unknowable on hardware)
    full_scale: NDArray[np.float64]  # per load channel, largest |load| applied
    crosstalk_vs_geometric: NDArray[np.float64]  # [% FS] fitted vs Eq A.5
    validation_fitted: NDArray[np.float64]  # rms error per channel on held-out loads
    validation_geometric: NDArray[np.float64]
    cases: tuple[str, ...]
    design_condition: float  # condition number of the fitting cell forces (well posed: small)

    @staticmethod
    def worst(k: NDArray[np.float64]) -> NDArray[np.float64]:
        """Largest |off-diagonal| entry of each row of a crosstalk matrix [% FS]."""
        off = np.abs(k) * (1 - np.eye(6))
        out: NDArray[np.float64] = off.max(axis=1)
        return out


def _true_geometry(nominal: SixAxisGeometry, error: float, rng: np.random.Generator) -> Any:
    keys = ("dX1y", "dX2y", "dX12z", "dYx", "dYz", "dZ1x", "dZ23x", "dZ2y", "dZ3y")
    vals = {k: getattr(nominal, k) + rng.normal(0.0, error) for k in keys}
    return SixAxisGeometry(**vals)


def _in_disc(rng: np.random.Generator, radius: float, axis: int) -> NDArray[np.float64]:
    """A point uniformly in a disc of ``radius`` across the tube (normal to ``axis``)."""
    r = radius * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    d = np.zeros(3)
    others = [i for i in range(3) if i != axis]
    d[others[0]], d[others[1]] = r * np.cos(a), r * np.sin(a)
    return d


def _mounting(
    cases: tuple[LoadCase, ...],
    true_geo: Any,
    samples: int,
    radius: float,
    noise: float,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cell forces measured and loads known (theoretical points) for one mounting of each case."""
    cells, loads = [], []
    level = np.linspace(0.05, 1.0, samples)
    for c in cases:
        f = np.outer(level * c.peak, c.direction)
        axis = int(np.argmax(np.abs(c.direction)))
        shift = _in_disc(rng, radius, axis) if c.tube else np.zeros(3)
        x = true_geo.cell_forces(f, np.asarray(c.point) + shift)
        cells.append(x + rng.normal(0.0, noise, x.shape))
        loads.append(SixAxisGeometry.applied_loads(f, c.point))
    return np.concatenate(cells), np.concatenate(loads)


def calibrate_sixclc(
    nominal: SixAxisGeometry,
    *,
    samples: int = 200,
    point_radius: float = TUBE_RADIUS,
    geometry_error: float = 0.5e-3,
    cell_noise: float = 1.5,
    seed: int = 0,
    cases: tuple[LoadCase, ...] = LOAD_CASES,
) -> SixClcCalibration:
    """Fit, validate and compare a 6clc's matrix on the virtual rig (see the module docstring).

    Parameters
    ----------
    nominal : SixAxisGeometry
        The rig file's geometry (Eq A.5 / A.6).
    samples : int
        Load levels per case and mounting.
    point_radius : float
        [m] how far the true point of a tube case may lie from the theoretical one.
    geometry_error : float
        [m] rms error of each true distance against the nominal.
    cell_noise : float
        [N] rms noise of each cell force (bridge noise 1e-7 V/V is about 1.5 N).
    seed : int
        Seed of the points, geometry and noise.
    """
    if samples < 2:
        raise CalibrationError(f"need at least 2 samples per load case, got {samples}")
    rng = np.random.default_rng(seed)
    true_geo = _true_geometry(nominal, geometry_error, rng)
    c_fit, l_fit = _mounting(cases, true_geo, samples, point_radius, cell_noise, rng)
    c_val, l_val = _mounting(cases, true_geo, samples, point_radius, cell_noise, rng)
    fit = fit_matrix(c_fit, l_fit)
    fs = np.max(np.abs(l_fit), axis=0)
    geo = nominal.matrix

    def rms(m: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = np.sqrt(np.mean((c_val @ m.T - l_val) ** 2, axis=0))
        return out

    return SixClcCalibration(
        fit=fit,
        geometric=geo,
        true=true_geo.matrix,
        full_scale=fs,
        crosstalk_vs_geometric=crosstalk(fit.matrix, geo, fs),
        validation_fitted=rms(fit.matrix),
        validation_geometric=rms(geo),
        cases=tuple(c.name for c in cases),
        design_condition=float(np.linalg.cond(c_fit / np.abs(c_fit).max(axis=0))),
    )


def matrix_text(cal: SixClcCalibration, name: str, source: str) -> str:
    """The fitted matrix as a ``matrix6/1`` YAML file (rows: loads; columns: cells)."""
    data = {
        "rigdaq": MATRIX_SCHEMA,
        "loadcell": name,
        "date": dt.datetime.now(dt.UTC).date().isoformat(),
        "source": source,
        "rows": list(LOAD_ORDER),
        "columns": list(CELL_ORDER),
        "matrix": [[float(f"{v:.9g}") for v in row] for row in cal.fit.matrix],
        "std_error": [[float(f"{v:.4g}") for v in row] for row in cal.fit.std_error],
        "validation_rms": [float(f"{v:.4g}") for v in cal.validation_fitted],
    }
    return "# 6clc matrix calibrated as a unit (rigdaq calibrate --six-axis).\n" + yaml.safe_dump(
        data, sort_keys=False
    )


def write_matrix(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically; an existing file is never replaced."""
    if path.exists():
        raise CalibrationError(f"{path} exists: remove or rename it first (never overwritten)")
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    try:
        load_matrix(f.name)
        os.link(f.name, path)
    finally:
        os.unlink(f.name)


def summary(cal: SixClcCalibration, name: str) -> str:
    """Text table of the result, one row per load channel."""
    worst = cal.worst(cal.crosstalk_vs_geometric)
    lines = [
        f"6clc {name}: matrix fitted on load cases {', '.join(cal.cases)} "
        "(Table A.4 plus mirrored cases), validated on a held-out mounting",
        f"design condition number {cal.design_condition:.3g} (column-scaled cell forces)",
        f"{'load':<4} {'FS':>10} {'rms fit':>10} {'rms Eq A.5':>11} {'xtalk vs A.5 [%FS]':>19}",
    ]
    for i, ch in enumerate(LOAD_ORDER):
        lines.append(
            f"{ch:<4} {cal.full_scale[i]:>10.4g} {cal.validation_fitted[i]:>10.4g} "
            f"{cal.validation_geometric[i]:>11.4g} {worst[i]:>19.3f}"
        )
    return "\n".join(lines)
