"""Calibration statistics: hysteresis of a record and ISO 376-style errors of repeated series.

These follow the definitions of ISO 376 (force-proving instruments) so that results read
familiarly; they are computed from rigdaq's own virtual or recorded runs and are **not an
accredited calibration**.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import CalibrationError

NOT_ACCREDITED = "ISO 376-style statistics computed by rigdaq; not an accredited calibration"


def loading_mask(reference_force: ArrayLike) -> NDArray[np.bool_]:
    """True where |F_ref| is increasing (loading), False where it decreases (unloading).

    The direction of each sample is that of the next change of |F_ref|, so dwells take the
    direction they end with.
    """
    a = np.abs(np.asarray(reference_force, dtype=float))
    d = np.diff(a, append=a[-1:])
    idx = np.flatnonzero(d != 0)
    if idx.size == 0:
        return np.ones(a.shape, dtype=bool)
    nxt = idx[np.minimum(np.searchsorted(idx, np.arange(a.size)), idx.size - 1)]
    return d[nxt] > 0


@dataclass(frozen=True)
class Hysteresis:
    """Loading minus unloading error at the same reference force, per bin [N]."""

    force: NDArray[np.float64]  # bin centres [N]
    difference: NDArray[
        np.float64
    ]  # mean(err | loading) - mean(err | unloading) [N], NaN if a side is empty
    max_abs: float


def hysteresis(cell_force: ArrayLike, reference_force: ArrayLike, bins: int = 20) -> Hysteresis:
    """Hysteresis of a cell against its reference: loading vs unloading at equal reference force.

    The error e = F_cell - F_ref is averaged in ``bins`` equal bins of F_ref, separately for
    loading and unloading samples (:func:`loading_mask`); the hysteresis is their difference.
    """
    c = np.asarray(cell_force, dtype=float)
    r = np.asarray(reference_force, dtype=float)
    if c.shape != r.shape or c.ndim != 1:
        raise CalibrationError("cell and reference force must be 1-D records of equal length")
    err = c - r
    up = loading_mask(r)
    edges = np.linspace(r.min(), r.max(), bins + 1)
    k = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, bins - 1)
    diff = np.full(bins, np.nan)
    for b in range(bins):
        lo, un = err[(k == b) & up], err[(k == b) & ~up]
        if lo.size and un.size:
            diff[b] = lo.mean() - un.mean()
    finite = diff[np.isfinite(diff)]
    return Hysteresis(
        force=0.5 * (edges[1:] + edges[:-1]),
        difference=diff,
        max_abs=float(np.max(np.abs(finite))) if finite.size else 0.0,
    )


@dataclass(frozen=True)
class Iso376:
    """Relative errors in percent per force level (ISO 376 names), plus the zero error."""

    forces: NDArray[np.float64]
    reproducibility: NDArray[np.float64]  # b: spread of the increasing series over mean
    repeatability: NDArray[np.float64]  # b': |X2 - X1| over their mean (same mounting)
    reversibility: NDArray[np.float64]  # v: (decreasing - increasing) / increasing, max |.|
    interpolation: NDArray[np.float64]  # fc: mean reading vs a fitted polynomial
    zero: float  # f0: (zero after - zero before) / full scale
    note: str = NOT_ACCREDITED


def iso376_statistics(
    forces: ArrayLike,
    increasing: ArrayLike,
    decreasing: ArrayLike | None = None,
    zero_before: float = 0.0,
    zero_after: float = 0.0,
    full_scale: float | None = None,
    degree: int = 1,
) -> Iso376:
    """ISO 376-style errors of repeated calibration series.

    Parameters
    ----------
    forces : (m,) array_like
        Reference force levels [N] (non-zero).
    increasing : (r, m) array_like
        Cell readings at each level on r >= 2 increasing series; rows 0 and 1 share a mounting
        (repeatability), all rows give the reproducibility.
    decreasing : (r2, m) array_like, optional
        Readings on decreasing series; row i pairs with increasing row i (reversibility).
    zero_before, zero_after : float
        Readings at zero force before and after the series [N].
    full_scale : float, optional
        For the zero error; default the largest |force|.
    degree : int
        Degree (1 to 3) of the interpolation polynomial reading = p(force).

    Notes
    -----
    With X_ij the reading of series i at level j and X_r the mean of the increasing series:
    b = (max_i X - min_i X) / X_r; b' = |X_1 - X_0| / ((X_0 + X_1) / 2);
    v = max_i |X_dec,i - X_inc,i| / |X_inc,i| (signed value of the largest);
    fc = (X_r - p(F)) / p(F); f0 = (zero_after - zero_before) / full_scale; all x 100.
    """
    f = np.asarray(forces, dtype=float)
    x = np.atleast_2d(np.asarray(increasing, dtype=float))
    if x.shape[1] != f.size or x.shape[0] < 2:
        raise CalibrationError(
            f"increasing must be (series >= 2, levels = {f.size}), got shape {x.shape}"
        )
    if np.any(f == 0):
        raise CalibrationError("force levels must be non-zero (zero is measured separately)")
    if not 1 <= degree <= 3 or degree >= f.size:
        raise CalibrationError(f"degree must be 1..3 and below the number of levels, got {degree}")
    xr = x.mean(axis=0)
    b = np.abs((x.max(axis=0) - x.min(axis=0)) / xr) * 100
    bp = np.abs((x[1] - x[0]) / ((x[0] + x[1]) / 2)) * 100
    if decreasing is None:
        v = np.full(f.size, np.nan)
    else:
        d = np.atleast_2d(np.asarray(decreasing, dtype=float))
        if d.shape[1] != f.size or d.shape[0] > x.shape[0]:
            raise CalibrationError(f"decreasing must be (<= {x.shape[0]}, {f.size}), got {d.shape}")
        rel = (d - x[: d.shape[0]]) / np.abs(x[: d.shape[0]]) * 100
        v = rel[np.argmax(np.abs(rel), axis=0), np.arange(f.size)]
    p = np.polynomial.Polynomial.fit(f, xr, degree)
    fc = (xr - p(f)) / p(f) * 100
    fs = float(full_scale) if full_scale else float(np.max(np.abs(f)))
    return Iso376(f, b, bp, v, fc, (zero_after - zero_before) / fs * 100)
