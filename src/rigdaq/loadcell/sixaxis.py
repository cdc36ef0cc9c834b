"""Six-component load cell (6clc): geometry, Eq A.4/A.5/A.6 and the application point (A.8-A.12)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import GeometryError

CELL_ORDER = ("X1", "X2", "Y", "Z1", "Z2", "Z3")
LOAD_ORDER = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
MAX_CONDITION = 1e6
"""Geometries with cond(A) above this are refused: cell-force noise would be amplified ~1e6x."""


@dataclass(frozen=True)
class ApplicationPoint:
    """Recovered application point of the applied force (Kat 2012, Eq A.8-A.12).

    ``point`` (dx, dy, dz) [m] with the known coordinate as given; ``residual`` the check
    equation's value per sample [N.m] (Eq A.11 for known dz, A.12 for known dx), with its
    ``residual_mean`` and ``residual_std`` over the record.
    """

    point: NDArray[np.float64]
    residual: NDArray[np.float64]
    residual_mean: float
    residual_std: float
    known_axis: str


@dataclass(frozen=True)
class SixAxisGeometry:
    """Distances [m] from the 6clc's centre of volume to the cells' lines of action (App. A.2).

    Symbols as in Kat (2012): dX1y, dX2y (y-distance to X1, X2), dX12z (z-distance to X1 and X2),
    dYx, dYz (x- and z-distance to Y), dZ1x (x-distance to Z1), dZ23x (x-distance to Z2 and Z3),
    dZ2y, dZ3y (y-distance to Z2, Z3). A singular or badly conditioned geometry is refused.
    """

    dX1y: float
    dX2y: float
    dX12z: float
    dYx: float
    dYz: float
    dZ1x: float
    dZ23x: float
    dZ2y: float
    dZ3y: float
    matrix: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        values = [getattr(self, n) for n in _DISTANCES]
        if not all(np.isfinite(v) for v in values):
            raise GeometryError(
                f"6clc distances must be finite, got {dict(zip(_DISTANCES, values, strict=True))}"
            )
        a = np.array(
            [
                [1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
                [0.0, 0.0, self.dYz, 0.0, -self.dZ2y, self.dZ3y],
                [-self.dX12z, -self.dX12z, 0.0, self.dZ1x, -self.dZ23x, -self.dZ23x],
                [-self.dX1y, self.dX2y, self.dYx, 0.0, 0.0, 0.0],
            ]
        )
        a.setflags(write=False)
        object.__setattr__(self, "matrix", a)
        cond = self.condition_number
        if not np.isfinite(cond) or cond > MAX_CONDITION:
            raise GeometryError(
                f"6clc geometry is singular or badly conditioned: det(A) = {self.determinant:.3g}, "
                f"cond(A) = {cond:.3g} (must be <= {MAX_CONDITION:.0e}); check the distances "
                "(Eq A.6 needs dZ1x + dZ23x != 0, dZ2y + dZ3y != 0 and dX1y + dX2y != 0)"
            )

    @classmethod
    def symmetric(cls, d1: float, d2: float, d3: float) -> SixAxisGeometry:
        """The symmetric build of Kat (2012): dX1y = dX2y = dZ2y = dZ3y = d1,
        dYx = dX12z = dYz = d2, dZ1x = dZ23x = d3 (thesis: 0.045, 0.035, 0.0825 m)."""
        return cls(dX1y=d1, dX2y=d1, dX12z=d2, dYx=d2, dYz=d2, dZ1x=d3, dZ23x=d3, dZ2y=d1, dZ3y=d1)

    @property
    def determinant(self) -> float:
        """det(A) of Eq A.6 [m^3]."""
        return float(np.linalg.det(self.matrix))

    @property
    def condition_number(self) -> float:
        """2-norm condition number of A (Eq A.6); noise amplification from loads to cells."""
        with np.errstate(divide="ignore"):
            return float(np.linalg.cond(self.matrix))

    def equivalent_loads(self, cell_forces: ArrayLike) -> NDArray[np.float64]:
        """Eq A.5: loads (Fx, Fy, Fz, Mx, My, Mz) at the cv from cells (X1, X2, Y, Z1, Z2, Z3).

        Broadcasts over leading axes: shape (..., 6) -> (..., 6). Equals ``A @ x``.
        """
        x = np.asarray(cell_forces, dtype=float)
        if x.shape[-1:] != (6,):
            raise ValueError(f"cell_forces must have a last axis of 6, got shape {x.shape}")
        out: NDArray[np.float64] = x @ self.matrix.T
        return out

    def cell_forces(self, force: ArrayLike, point: ArrayLike) -> NDArray[np.float64]:
        """Eq A.6: cell forces x solving A x = b for an applied force FA at (dx, dy, dz)."""
        b = self.applied_loads(force, point)
        x: NDArray[np.float64] = np.linalg.solve(self.matrix, b[..., None])[..., 0].astype(float)
        return x

    @staticmethod
    def applied_loads(force: ArrayLike, point: ArrayLike) -> NDArray[np.float64]:
        """Eq A.4: equivalent loads at the cv of a force FA = (FAx, FAy, FAz) at (dx, dy, dz)."""
        f = np.asarray(force, dtype=float)
        p = np.broadcast_to(np.asarray(point, dtype=float), f.shape)
        if f.shape[-1:] != (3,):
            raise ValueError(f"force must have a last axis of 3, got shape {f.shape}")
        m = np.cross(p, f)
        return np.concatenate([f, m], axis=-1)

    def application_point(
        self,
        cell_forces: ArrayLike,
        known_axis: Literal["x", "y", "z"],
        value: float,
    ) -> ApplicationPoint:
        """Recover the applied force's point from a record of cell forces (Eq A.8-A.12).

        The moment equations (Eq A.9/A.10) fix only the line of action, so one coordinate must be
        known. With dz known (load cases 1, 2): dy = (Mx + dz FAy) / FAz, dx = (dz FAx - My) / FAz,
        check Eq A.11: dx FAy - dy FAx - Mz = 0. With dx known (case 4):
        dy = (dx FAy - Mz) / FAx, dz = (My + dx FAz) / FAx, check Eq A.12:
        dy FAz - dz FAy - Mx = 0. With dy known (by the same algebra): dx = (Mz + dy FAx) / FAy,
        dz = (dy FAz - Mx) / FAy, check dz FAx - dx FAz - My = 0.

        Over a record the two unknowns are the least-squares solution of those per-sample
        equations (weighted by the dividing force component, so samples near zero load do not
        dominate); the check residual is evaluated per sample at that point.
        """
        loads = self.equivalent_loads(np.atleast_2d(np.asarray(cell_forces, dtype=float)))
        fx, fy, fz, mx, my, mz = loads.T
        d = float(value)
        if known_axis == "z":
            den, dy_num, dx_num = fz, mx + d * fy, d * fx - my
            p1, p2 = _ls(dx_num, den), _ls(dy_num, den)
            point = np.array([p1, p2, d])
            res = point[0] * fy - point[1] * fx - mz
        elif known_axis == "x":
            den = fx
            p_y, p_z = _ls(d * fy - mz, den), _ls(my + d * fz, den)
            point = np.array([d, p_y, p_z])
            res = point[1] * fz - point[2] * fy - mx
        elif known_axis == "y":
            den = fy
            p_x, p_z = _ls(mz + d * fx, den), _ls(d * fz - mx, den)
            point = np.array([p_x, d, p_z])
            res = point[2] * fx - point[0] * fz - my
        else:
            raise ValueError(f"known_axis must be 'x', 'y' or 'z', got {known_axis!r}")
        return ApplicationPoint(
            point=point,
            residual=res,
            residual_mean=float(np.mean(res)),
            residual_std=float(np.std(res)),
            known_axis=known_axis,
        )


_DISTANCES = ("dX1y", "dX2y", "dX12z", "dYx", "dYz", "dZ1x", "dZ23x", "dZ2y", "dZ3y")


def _ls(numerator: NDArray, force: NDArray) -> float:
    """Least-squares c in c * force = numerator over a record."""
    ff = float(force @ force)
    if ff == 0.0:
        raise GeometryError(
            "the force component that fixes the application point is zero throughout the record"
        )
    return float(numerator @ force / ff)
