"""Checking a signal against the rig's stroke, velocity and acceleration limits before motion."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import SignalError

__all__ = ["LimitViolation", "SignalPeaks", "check_limits", "finite_differences"]


class LimitViolation(SignalError):
    """A signal exceeds one of the rig's limits; names the limit, the time and the value."""

    def __init__(
        self, name: str, limit: str, time: float, value: float, bound: float, unit: str
    ) -> None:
        self.name = name
        self.limit = limit
        self.time = time
        self.value = value
        self.bound = bound
        super().__init__(
            f"signal {name!r} exceeds the {limit} limit at t = {time:.4f} s:"
            f" {value:.6g} {unit} beyond {bound:.6g} {unit}"
        )


@dataclass(frozen=True)
class SignalPeaks:
    """Extremes of a signal that passed :func:`check_limits` (unit, unit/s, unit/s^2)."""

    minimum: float
    maximum: float
    peak_velocity: float
    peak_acceleration: float


def finite_differences(
    t: ArrayLike, x: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Velocity and acceleration of a sampled signal by finite differences.

    Notes
    -----
    Velocity: second-order central differences (``numpy.gradient``; one-sided at the ends).
    Acceleration: the three-point second difference, for spacings h1 = t_i - t_(i-1) and
    h2 = t_(i+1) - t_i,

        a_i = 2 ((x_(i+1) - x_i) / h2 - (x_i - x_(i-1)) / h1) / (h1 + h2),

    i.e. (x_(i+1) - 2 x_i + x_(i-1)) / h^2 on a uniform grid, repeated at the end samples.
    For a sinusoid of angular frequency w both under-read by less than (w h)^2 / 6.

    Examples
    --------
    >>> v, a = finite_differences([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 4.0, 9.0])
    >>> v.tolist(), a.tolist()
    ([1.0, 2.0, 4.0, 5.0], [2.0, 2.0, 2.0, 2.0])
    """
    tt = np.asarray(t, dtype=np.float64)
    xx = np.asarray(x, dtype=np.float64)
    if tt.size < 3:
        return np.zeros_like(xx), np.zeros_like(xx)
    velocity = np.gradient(xx, tt)
    h1 = np.diff(tt)[:-1]
    h2 = np.diff(tt)[1:]
    inner = 2.0 * (np.diff(xx)[1:] / h2 - np.diff(xx)[:-1] / h1) / (h1 + h2)
    return velocity, np.concatenate(([inner[0]], inner, [inner[-1]]))


def check_limits(
    t: ArrayLike,
    x: ArrayLike,
    *,
    stroke: tuple[float, float],
    max_velocity: float,
    max_acceleration: float,
    name: str = "signal",
    unit: str = "m",
) -> SignalPeaks:
    """Refuse a signal that leaves the stroke or exceeds the velocity or acceleration limit.

    Parameters
    ----------
    t, x : array_like
        Strictly increasing sample times [s] and the signal [m] (or [N] with ``unit="N"``).
    stroke : (float, float)
        Lowest and highest allowed value (compression negative).
    max_velocity, max_acceleration : float
        Largest allowed magnitude of the finite-difference velocity and acceleration
        (:func:`finite_differences`); ``math.inf`` disables a check.
    name, unit : str
        Used in the error message.

    Returns
    -------
    SignalPeaks
        The signal's extremes, when every limit holds.

    Raises
    ------
    LimitViolation
        At the earliest sample breaking a limit (stroke checked first, then velocity, then
        acceleration), naming the limit, the time and the value.
    SignalError
        If the arrays are malformed or not finite, or the limits are not ordered.

    Examples
    --------
    >>> check_limits([0.0, 1.0, 2.0], [0.0, -0.5, 0.0], stroke=(-1.0, 0.0),
    ...              max_velocity=1.0, max_acceleration=2.0)
    SignalPeaks(minimum=-0.5, maximum=0.0, peak_velocity=0.5, peak_acceleration=1.0)
    """
    tt, xx = _validated(t, x, name)
    low, high = (float(v) for v in stroke)
    if not (low < high and max_velocity > 0.0 and max_acceleration > 0.0):
        raise SignalError(f"limits must have stroke min < max and positive rates, got {stroke}")
    _check_stroke(tt, xx, low, high, name, unit)
    velocity, acceleration = finite_differences(tt, xx)
    speed = np.abs(velocity)
    _first_breach(tt, velocity, speed > max_velocity, "velocity", max_velocity, name, f"{unit}/s")
    accel = np.abs(acceleration)
    over = accel > max_acceleration
    _first_breach(tt, acceleration, over, "acceleration", max_acceleration, name, f"{unit}/s^2")
    return SignalPeaks(float(xx.min()), float(xx.max()), float(speed.max()), float(accel.max()))


def _check_stroke(
    t: NDArray[np.float64], x: NDArray[np.float64], low: float, high: float, name: str, unit: str
) -> None:
    outside = (x < low) | (x > high)
    if np.any(outside):
        i = int(np.argmax(outside))
        limit, bound = ("stroke minimum", low) if x[i] < low else ("stroke maximum", high)
        raise LimitViolation(name, limit, float(t[i]), float(x[i]), bound, unit)


def _validated(
    t: ArrayLike, x: ArrayLike, name: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    tt = np.asarray(t, dtype=np.float64)
    xx = np.asarray(x, dtype=np.float64)
    if tt.ndim != 1 or tt.shape != xx.shape or tt.size == 0:
        raise SignalError(f"signal {name!r}: t and x must be 1-D arrays of the same length")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(xx))):
        raise SignalError(f"signal {name!r} holds non-finite samples")
    if np.any(np.diff(tt) <= 0.0):
        raise SignalError(f"signal {name!r}: sample times must be strictly increasing")
    return tt, xx


def _first_breach(
    t: NDArray[np.float64],
    values: NDArray[np.float64],
    breached: NDArray[np.bool_],
    limit: str,
    bound: float,
    name: str,
    unit: str,
) -> None:
    if not math.isinf(bound) and np.any(breached):
        i = int(np.argmax(breached))
        shown = math.copysign(bound, values[i])
        raise LimitViolation(name, limit, float(t[i]), float(values[i]), shown, unit)
