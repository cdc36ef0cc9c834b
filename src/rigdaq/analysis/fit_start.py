"""Starting values of an EPLS fit by the thesis procedure (Kat (2012) Ch 3 section 2, Fig 3.20).

The thesis reads k, kL, kUL and the yield fraction off the branches of a record:
:func:`initial_estimates` does that automatically, and :func:`rigdaq.analysis.fit.fit_epls`
refines every parameter from there by least squares.
"""

import numpy as np
from numpy.typing import NDArray

from rigdaq.analysis.loops import Branch, Record
from rigdaq.errors import CalibrationError

__all__ = ["initial_estimates", "noise_sigma"]

FloatArray = NDArray[np.float64]


def noise_sigma(force: FloatArray) -> float:
    """Noise standard deviation from the MAD of second differences (robust to the signal)."""
    d2 = np.diff(force, n=2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def _long_branches(x: FloatArray, record: Record) -> list[Branch]:
    """Branches spanning at least half the outer loop (the thesis reads its lines off those)."""
    span = record.outer.span if record.outer else float(np.ptp(x))
    return [b for b in record.branches if abs(x[b.stop] - x[b.start]) >= 0.5 * span]


def _layered_slope(x: FloatArray, force: FloatArray, picked: list[NDArray[np.intp]]) -> float:
    """Least-squares slope of a line through the origin over the picked samples."""
    idx = np.concatenate(picked) if picked else np.empty(0, np.intp)
    norm = float(np.dot(x[idx], x[idx]))
    if not norm > 0.0:
        raise CalibrationError("no layered branch long enough to fit a layered stiffness")
    return float(np.dot(force[idx], x[idx])) / norm


def _layered_samples(x: FloatArray, b: Branch, loading: bool) -> NDArray[np.intp]:
    """Second half of a branch, on the loading (away from 0) or unloading side."""
    idx = np.arange(b.start, b.stop + 1)
    s = np.abs(x[idx] - x[b.start])
    away = x[idx] * b.direction > 0
    keep = (s > 0.5 * s[-1]) & (away == loading) & (np.abs(x[idx]) > 0.1 * np.abs(x).max())
    return idx[keep]


def _solid_slope(
    x: FloatArray, force: FloatArray, branches: list[Branch], kL: float, kUL: float
) -> float:
    """k: median secant slope from each turning point over its first part (Fig 3.20)."""
    fmax = float(np.abs(force).max())
    slopes = []
    for b in branches:
        f_tp, x_tp = force[b.start], x[b.start]
        if abs(f_tp) < 0.3 * fmax:
            continue
        width = max((kL - kUL) * abs(x_tp), 0.05 * abs(f_tp))
        idx = np.arange(b.start + 1, b.stop + 1)
        df = np.abs(force[idx] - f_tp)
        first_out = np.flatnonzero(df > 0.35 * width)
        end = first_out[0] if first_out.size else idx.size
        win = idx[:end][df[:end] > 0.05 * width]
        if win.size:
            slopes.append(np.median((force[win] - f_tp) / (x[win] - x_tp)))
    if not slopes:
        raise CalibrationError("no turning point with a measurable solid-beam slope")
    return float(np.median(slopes))


def _yield_fraction(
    x: FloatArray, force: FloatArray, branches: list[Branch], k: float, sigma: float
) -> float:
    """fy by Eq 3.4: where an unloading branch leaves the solid line, over its TP force."""
    fmax = float(np.abs(force).max())
    fractions = []
    for b in branches:
        f_tp, x_tp = force[b.start], x[b.start]
        if abs(f_tp) < 0.3 * fmax or x_tp * b.direction >= 0:
            continue
        idx = np.arange(b.start, b.stop + 1)
        dev = np.abs(force[idx] - (f_tp + k * (x[idx] - x_tp)))
        off = np.flatnonzero(dev > max(4.0 * sigma, 0.01 * abs(f_tp)))
        if off.size:
            fractions.append(force[idx[off[0]]] / f_tp)
    return float(np.clip(np.median(fractions), 0.5, 0.99)) if fractions else 0.87


def initial_estimates(
    x: FloatArray, force: FloatArray, record: Record, model: str
) -> dict[str, float]:
    """Starting values by the thesis procedure (Kat (2012) Fig 3.20, Eq 3.4).

    kL and kUL are lines through the origin fitted to the layered halves of the long loading and
    unloading branches; k is the slope from each turning point to where the curve leaves the
    solid line; fy is the force where an unloading branch deviates from that line over its
    turning-point force (Eq 3.4).
    """
    long = _long_branches(x, record)
    kL = _layered_slope(x, force, [_layered_samples(x, b, True) for b in long])
    kUL = _layered_slope(x, force, [_layered_samples(x, b, False) for b in long])
    kL, kUL = max(kL, kUL), min(kL, kUL)
    k = max(_solid_slope(x, force, long, kL, kUL), 1.2 * kL)
    params = {"k": k, "kL": kL, "kUL": kUL}
    if model == "elastic-nonlinear":
        params["fy"] = _yield_fraction(x, force, long, k, noise_sigma(force))
    return params
