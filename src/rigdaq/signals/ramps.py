"""Time grids and raised-cosine level changes, the building blocks of every signal's taper."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import SignalError

__all__ = ["require_sample_rate", "smooth_steps", "time_grid"]


def require_sample_rate(sample_rate: float, highest_frequency: float) -> float:
    """Return ``sample_rate`` as a float, refusing it unless above twice ``highest_frequency``.

    Parameters
    ----------
    sample_rate : float
        Samples per second [Hz].
    highest_frequency : float
        Highest frequency the signal contains [Hz].

    Raises
    ------
    SignalError
        If the rate is not finite and positive or does not exceed the Nyquist rate.
    """
    rate = float(sample_rate)
    if not math.isfinite(rate) or rate <= 0.0:
        raise SignalError(f"sample rate must be a positive number of Hz, got {sample_rate!r}")
    if rate <= 2.0 * highest_frequency:
        raise SignalError(
            f"sample rate {rate:g} Hz is too low for a signal reaching {highest_frequency:g} Hz:"
            f" it must exceed {2.0 * highest_frequency:g} Hz"
        )
    return rate


def time_grid(duration: float, sample_rate: float) -> NDArray[np.float64]:
    """Uniform sample times from 0 covering ``duration``: ``k / sample_rate``, k = 0..ceil(D fs).

    The last sample lies at or just after ``duration`` so that a signal which has come to rest
    at ``duration`` ends on a sample at rest.

    Examples
    --------
    >>> time_grid(1.0, 4.0).tolist()
    [0.0, 0.25, 0.5, 0.75, 1.0]
    """
    n = math.ceil(duration * sample_rate - 1e-9)
    return np.arange(n + 1, dtype=np.float64) / sample_rate


def smooth_steps(
    t: ArrayLike, knot_times: ArrayLike, knot_values: ArrayLike
) -> NDArray[np.float64]:
    """Piecewise level history through knots, joined by raised-cosine ramps.

    Parameters
    ----------
    t : array_like
        Times at which to evaluate [s].
    knot_times : array_like
        Non-decreasing knot times [s]; two equal times make an instant step.
    knot_values : array_like
        Value at each knot. Equal consecutive values make a dwell.

    Returns
    -------
    ndarray
        The history at ``t``; before the first knot it holds the first value, after the last
        knot the last value.

    Notes
    -----
    Between knots (t_a, y_a) and (t_b, y_b), with u = (t - t_a) / (t_b - t_a),

        s(u) = (1 - cos(pi u)) / 2,    y = y_a (1 - s) + y_b s,

    so the value and the slope are continuous (the slope is zero at every knot) and the slope
    peaks at pi / 2 times the mean slope. Writing y as a weighted sum rather than
    y_a + (y_b - y_a) s makes y exactly y_b at u = 1, and clipping it to [y_a, y_b] keeps
    rounding from overshooting a level.

    Examples
    --------
    >>> smooth_steps([0.0, 0.5, 1.0, 2.0], [0.0, 1.0], [0.0, 2.0]).round(12).tolist()
    [0.0, 1.0, 2.0, 2.0]
    """
    tt = np.asarray(t, dtype=np.float64)
    kt = np.asarray(knot_times, dtype=np.float64)
    kv = np.asarray(knot_values, dtype=np.float64)
    if kt.ndim != 1 or kt.shape != kv.shape or kt.size == 0:
        raise SignalError("knot times and values must be 1-D arrays of the same non-zero length")
    if np.any(np.diff(kt) < 0.0):
        raise SignalError("knot times must be non-decreasing")
    index = np.clip(np.searchsorted(kt, tt, side="right") - 1, 0, kt.size - 1)
    nxt = np.minimum(index + 1, kt.size - 1)
    span = kt[nxt] - kt[index]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(span > 0.0, (tt - kt[index]) / span, 0.0)
    u = np.clip(u, 0.0, 1.0)
    s = 0.5 * (1.0 - np.cos(np.pi * u))
    low, high = np.minimum(kv[index], kv[nxt]), np.maximum(kv[index], kv[nxt])
    return np.clip(kv[index] * (1.0 - s) + kv[nxt] * s, low, high)
