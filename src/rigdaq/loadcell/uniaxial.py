"""Uni-axial strain-gauge cell: force (Eq A.1), Young's-modulus fits, zero-return check."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import CalibrationError

FitMethod = Literal["minimax", "lstsq"]


def cell_force(strain: ArrayLike, youngs_modulus: float, area: float) -> NDArray[np.float64]:
    """Axial force of a uni-axial cell, Eq A.1 of Kat (2012): F = eps E A [N].

    Examples
    --------
    >>> float(cell_force(1e-3, 200e9, 1e-4))
    20000.0
    """
    return np.asarray(strain, dtype=float) * (float(youngs_modulus) * float(area))


@dataclass(frozen=True)
class ModulusFit:
    """Result of :func:`fit_youngs_modulus`: E [Pa], max and rms |eps E A - F_ref| [N]."""

    youngs_modulus: float
    max_error: float
    rms_error: float
    method: str
    n_samples: int

    def residuals(self, strain: ArrayLike, reference_force: ArrayLike, area: float) -> NDArray:
        """eps E A - F_ref for the fitted E [N]."""
        return cell_force(strain, self.youngs_modulus, area) - np.asarray(reference_force, float)


def _max_abs(a: NDArray, f: NDArray, e: float) -> float:
    return float(np.max(np.abs(a * e - f)))


def _minimax_modulus(a: NDArray, f: NDArray) -> float:
    """E minimising max_i |a_i E - f_i| exactly (a weighted one-centre problem on a line).

    With w_i = |a_i| and q_i = f_i / a_i the objective is max_i w_i |E - q_i|, convex and piecewise
    linear. Bisection on its subgradient brackets the optimum; the optimum is then the crossing of
    the steepest-rising line i (q_i <= E) and the steepest-falling line j (q_j >= E):
    E = (w_i q_i + w_j q_j) / (w_i + w_j). That crossing is re-taken at the new point until the
    pair no longer changes, which certifies optimality (the pair's value is a lower bound on the
    optimum and is attained).
    """
    nz = a != 0
    w, q = np.abs(a[nz]), f[nz] / a[nz]
    lo, hi = float(q.min()), float(q.max())
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        k = int(np.argmax(w * np.abs(mid - q)))
        if q[k] < mid:
            hi = mid
        else:
            lo = mid
    e = 0.5 * (lo + hi)
    for _ in range(len(q) + 1):
        below, above = q <= e, q >= e
        if not (below.any() and above.any()):
            break
        i = np.flatnonzero(below)[np.argmax((w * (e - q))[below])]
        j = np.flatnonzero(above)[np.argmax((w * (q - e))[above])]
        new = float((w[i] * q[i] + w[j] * q[j]) / (w[i] + w[j]))
        if _max_abs(w, w * q, new) >= _max_abs(w, w * q, e):
            break
        e = new
    return e


def fit_youngs_modulus(
    strain: ArrayLike,
    reference_force: ArrayLike,
    area: float,
    method: FitMethod = "minimax",
) -> ModulusFit:
    """Fit a cell's Young's modulus to a reference force history (Kat 2012, App. A.1 step 4).

    Parameters
    ----------
    strain : array_like
        Cell strain history [-].
    reference_force : array_like
        Force of the reference cell in series [N], same length.
    area : float
        Cross-section A [m^2]; the thesis trusts A more than E and fits E only.
    method : {"minimax", "lstsq"}
        ``minimax`` (the thesis's): minimise max |eps E A - F_ref|, solved exactly.
        ``lstsq``: minimise the sum of squares, E = sum(a F) / sum(a^2) with a = eps A.

    Returns
    -------
    ModulusFit
        E [Pa] with the max and rms error [N] of eps E A against the reference.
    """
    eps = np.asarray(strain, dtype=float).ravel()
    f = np.asarray(reference_force, dtype=float).ravel()
    if eps.shape != f.shape:
        raise CalibrationError(f"strain has {eps.size} samples, reference force {f.size}")
    if method not in ("minimax", "lstsq"):
        raise CalibrationError(f"method {method!r} unknown; valid: 'minimax', 'lstsq'")
    if area <= 0:
        raise CalibrationError(f"area must be > 0 m^2, got {area}")
    if not (np.all(np.isfinite(eps)) and np.all(np.isfinite(f))):
        raise CalibrationError("strain and reference force must be finite")
    a = eps * area
    if eps.size < 2 or np.ptp(a) == 0.0 or not np.any(a):
        raise CalibrationError("strain is flat: the cell is disconnected or was not loaded")
    e = _minimax_modulus(a, f) if method == "minimax" else float(a @ f / (a @ a))
    res = a * e - f
    return ModulusFit(
        youngs_modulus=e,
        max_error=float(np.max(np.abs(res))),
        rms_error=float(np.sqrt(np.mean(res**2))),
        method=method,
        n_samples=int(eps.size),
    )


def zero_return_offsets(
    cell_force: ArrayLike, reference_force: ArrayLike, unloaded_below: float
) -> NDArray[np.float64]:
    """Offset cell - reference [N] in each unloaded interval that follows a loaded one.

    The shakedown check of Kat (2012, App. A.1 step 2): after load removal a new cell did not
    return to the reference's zero. An interval is unloaded where |reference| < ``unloaded_below``;
    the offset is the mean difference over it. One value per load-unload cycle, in order; a cell
    is shaken down when these fall below a tolerance.
    """
    c = np.asarray(cell_force, dtype=float).ravel()
    r = np.asarray(reference_force, dtype=float).ravel()
    if c.shape != r.shape:
        raise CalibrationError(f"cell force has {c.size} samples, reference force {r.size}")
    unloaded = np.abs(r) < unloaded_below
    edges = np.diff(unloaded.astype(np.int8))
    starts = np.flatnonzero(edges == 1) + 1
    ends = np.flatnonzero(edges == -1) + 1
    out = []
    for s in starts:
        later = ends[ends > s]
        e = int(later[0]) if later.size else c.size
        out.append(float(np.mean(c[s:e] - r[s:e])))
    return np.asarray(out)
