"""The cells' conversion chain: bridge ratio -> strain -> force per cell, and six cells -> the
equivalent loads of a six-component load cell (Kat (2012) App. A.1, Eq A.1, Eq A.5).

Each cell enters the chain where its amplifier's output is: a bridge ratio Vo/Vex [V/V], a
strain [m/m] or a force [N] (a force-output amplifier). Pure numpy: SI arrays in and out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.loadcell.bridge import BridgeType, strain_from_ratio
from rigdaq.loadcell.uniaxial import cell_force

__all__ = ["QUANTITIES", "CellChain", "cell_chain", "equivalent_loads"]

#: What a cell channel may measure, in the order of the chain.
QUANTITIES = ("ratio", "strain", "force")


@dataclass(frozen=True)
class CellChain:
    """Each cell's bridge ratio [V/V], strain [m/m] and force [N], each (n, cells); a cell
    measured after the ratio has NaN ratios, one measured as a force the strain F / (E A)."""

    ratio: NDArray[np.float64]
    strain: NDArray[np.float64]
    force: NDArray[np.float64]


def _per_cell(value: ArrayLike, n: int) -> NDArray[np.float64]:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,))


def cell_chain(
    values: ArrayLike,
    gauge_factor: ArrayLike,
    poisson: ArrayLike,
    youngs_modulus: ArrayLike,
    area: ArrayLike,
    *,
    quantity: str | Sequence[str] = "ratio",
    bridge: BridgeType = "full-poisson",
) -> CellChain:
    """Ratio, strain and force of every cell from what its amplifier measures.

    Parameters
    ----------
    values : array_like
        (n, cells) SI values of each cell's channel: a ratio [V/V], strain [m/m] or force [N].
    gauge_factor, poisson, youngs_modulus, area : array_like
        Per cell (or one value for all): GF, nu, E [Pa], A [m^2].
    quantity : str or tuple of str
        What each cell's channel measures (one of :data:`QUANTITIES`, or one per cell).
    bridge : str
        Bridge type (:func:`rigdaq.loadcell.bridge.strain_from_ratio`).

    Notes
    -----
    Full Poisson bridge eps = 2 r / (GF (1 + nu)) (App. A.1); F = eps E A (Eq A.1). A strain
    enters at eps, a force at F (its strain F / (E A)).

    Examples
    --------
    >>> c = cell_chain([[1e-3]], 2.0, 0.3, 200e9, 1e-4)
    >>> round(float(c.strain[0, 0]), 12), round(float(c.force[0, 0]), 6)
    (0.000769230769, 15384.615385)
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 2:
        raise ValueError(f"values must be (n, cells), got shape {v.shape}")
    n = v.shape[1]
    kinds = np.broadcast_to(np.asarray(quantity), (n,))
    unknown = sorted(set(kinds.tolist()) - set(QUANTITIES))
    if unknown:
        raise ValueError(f"quantity must be one of {QUANTITIES}, got {unknown}")
    gf, nu = _per_cell(gauge_factor, n), _per_cell(poisson, n)
    stiffness = _per_cell(youngs_modulus, n) * _per_cell(area, n)
    is_ratio, is_strain, is_force = (kinds == q for q in QUANTITIES)
    if is_ratio.all() and np.all(gf == gf[0]) and np.all(nu == nu[0]):
        strain = strain_from_ratio(v, gf[0], nu[0], bridge=bridge)
        # Eq A.1 per cell, F = eps E A: cell_force() with every cell's E and A at once
        return CellChain(v, strain, cell_force(strain, 1.0, 1.0) * stiffness)
    strain = np.full_like(v, np.nan)
    for i in np.flatnonzero(is_ratio):
        strain[:, i] = strain_from_ratio(v[:, i], gf[i], nu[i], bridge=bridge)
    strain[:, is_strain] = v[:, is_strain]
    force = cell_force(strain, 1.0, 1.0) * stiffness
    force[:, is_force] = v[:, is_force]
    strain[:, is_force] = v[:, is_force] / stiffness[is_force]
    return CellChain(np.where(is_ratio, v, np.nan), strain, force)


def equivalent_loads(cell_forces: ArrayLike, matrix: ArrayLike) -> NDArray[np.float64]:
    """Eq A.5: loads (Fx, Fy, Fz, Mx, My, Mz) at a 6clc's centre, A x, from its six cell
    forces x (X1, X2, Y, Z1, Z2, Z3) and its matrix A (geometric, Eq A.6, or fitted).

    Broadcasts over leading axes: (..., 6) -> (..., 6).

    Examples
    --------
    >>> equivalent_loads([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], np.eye(6)).tolist()
    [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    """
    x = np.asarray(cell_forces, dtype=float)
    a = np.asarray(matrix, dtype=float)
    if x.shape[-1:] != (6,) or a.shape != (6, 6):
        raise ValueError(f"need (..., 6) cell forces and a 6x6 matrix, got {x.shape}, {a.shape}")
    out: NDArray[np.float64] = x @ a.T
    return out
