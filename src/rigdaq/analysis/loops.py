"""Split a force-displacement record into branches and loops at its turning points.

Kat (2012) Ch 3 section 2 reads the EPLS parameters off the branches between turning points:
TP_UL (loading -> unloading) and TP_L (unloading -> loading), loading meaning |F| increasing.
Turning points are found on the displacement with a hysteresis threshold, so noise smaller
than the threshold never makes a reversal.
"""

import itertools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import SignalError

__all__ = ["Branch", "Loop", "Record", "branches", "loops", "split_record", "turning_points"]

Kind = Literal["loading", "unloading", "mixed"]


@dataclass(frozen=True)
class Branch:
    """Samples ``start..stop`` (inclusive) between two turning points.

    ``direction`` is +1 when x increases; ``kind`` is "loading" (|F| increasing, moving away from
    x = 0), "unloading" (towards x = 0) or "mixed" (the branch crosses x = 0).
    """

    start: int
    stop: int
    direction: int
    kind: Kind


@dataclass(frozen=True)
class Loop:
    """Two consecutive branches from turning point ``start`` via ``turn`` back to ``stop``."""

    start: int
    turn: int
    stop: int
    x_min: float
    x_max: float

    @property
    def span(self) -> float:
        """Displacement range of the loop [m]."""
        return self.x_max - self.x_min


@dataclass(frozen=True)
class Record:
    """A record split into turning points, branches and loops (outer loop first)."""

    turning_points: NDArray[np.intp]
    branches: tuple[Branch, ...]
    outer: Loop | None
    inner: tuple[Loop, ...]


def _history(x: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1 or arr.size < 2:
        raise SignalError(f"need a 1-D history of at least 2 samples, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise SignalError("history contains NaN or Inf")
    return arr


def turning_points(x: ArrayLike, threshold: float) -> NDArray[np.intp]:
    """Indices of the turning points of x, the first and last sample included.

    Parameters
    ----------
    x : array_like
        Displacement history [m].
    threshold : float
        Hysteresis [m]: a running extreme becomes a turning point only once x has moved back
        from it by more than this.

    Returns
    -------
    ndarray of int
        Increasing sample indices; consecutive ones alternate between maxima and minima.

    Examples
    --------
    >>> turning_points([0.0, 1.0, 0.9, 1.1, 0.0, 0.5], threshold=0.2).tolist()
    [0, 3, 4, 5]
    """
    arr = _history(x)
    if not threshold >= 0.0:
        raise SignalError(f"threshold must be >= 0, got {threshold!r}")
    n = arr.size
    moved = np.flatnonzero(np.abs(arr - arr[0]) > threshold)
    if moved.size == 0:
        return np.asarray([0, n - 1] if n > 1 else [0], dtype=np.intp)
    ext = int(moved[0])
    d = 1 if arr[ext] > arr[0] else -1
    tps = [0]
    for j in range(ext + 1, n):
        v = arr[j]
        if (v - arr[ext]) * d > 0.0:
            ext = j
        elif (arr[ext] - v) * d > threshold:
            tps.append(ext)
            d = -d
            ext = j
    if tps[-1] != arr.size - 1:
        tps.append(arr.size - 1)
    return np.asarray(tps, dtype=np.intp)


def _kind(x: NDArray[np.float64], start: int, stop: int, direction: int) -> Kind:
    """Loading moves away from x = 0 (|F| grows on the layered lines), unloading towards it."""
    lo, hi = min(x[start], x[stop]), max(x[start], x[stop])
    if lo < 0.0 < hi:
        return "mixed"
    side = np.sign(x[start] + x[stop])
    return "loading" if side * direction > 0 else "unloading"


def branches(x: ArrayLike, threshold: float) -> tuple[Branch, ...]:
    """Branches between consecutive turning points (see :func:`turning_points`)."""
    arr = _history(x)
    tps = turning_points(arr, threshold)
    out = []
    for a, b in itertools.pairwise(tps):
        direction = 1 if arr[b] > arr[a] else -1
        out.append(Branch(int(a), int(b), direction, _kind(arr, int(a), int(b), direction)))
    return tuple(out)


def loops(x: ArrayLike, threshold: float) -> tuple[Loop, ...]:
    """Loops of two consecutive branches, starting at the first turning point after sample 0."""
    arr = _history(x)
    tps = turning_points(arr, threshold)
    out = []
    for j in range(1, tps.size - 2, 2):
        a, m, b = int(tps[j]), int(tps[j + 1]), int(tps[j + 2])
        seg = arr[a : b + 1]
        out.append(Loop(a, m, b, float(seg.min()), float(seg.max())))
    return tuple(out)


def split_record(x: ArrayLike, threshold: float | None = None) -> Record:
    """Turning points, branches, the outer loop (largest span) and the inner loops.

    Parameters
    ----------
    x : array_like
        Displacement history [m].
    threshold : float, optional
        Hysteresis for turning points [m]; default 2 % of the total displacement range.

    Returns
    -------
    Record
        ``outer`` is None when the record holds no complete loop.
    """
    arr = _history(x)
    if threshold is None:
        threshold = 0.02 * float(np.ptp(arr))
    all_loops = loops(arr, threshold)
    outer = max(all_loops, key=lambda lp: lp.span, default=None)
    inner = tuple(lp for lp in all_loops if lp is not outer)
    return Record(turning_points(arr, threshold), branches(arr, threshold), outer, inner)
