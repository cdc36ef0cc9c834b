"""Constant-amplitude sine sweeps (0.05 to 4 Hz in Kat (2012), the frequency-independence check)."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import SignalError
from rigdaq.signals.ramps import require_sample_rate, smooth_steps, time_grid

__all__ = ["SWEEP_METHODS", "SweepMethod", "sine_sweep", "sweep_frequency", "sweep_phase"]

SweepMethod = Literal["logarithmic", "linear"]
SWEEP_METHODS: tuple[SweepMethod, ...] = ("logarithmic", "linear")


def sweep_frequency(
    tau: ArrayLike, f0: float, f1: float, duration: float, method: SweepMethod = "logarithmic"
) -> NDArray[np.float64]:
    """Instantaneous frequency [Hz] at time ``tau`` from the start of the sweep.

    f0 before the sweep, f1 after it; in between f0 (f1/f0)^(tau/D) (logarithmic) or
    f0 + (f1 - f0) tau / D (linear).

    Examples
    --------
    >>> sweep_frequency([-1.0, 0.0, 5.0, 10.0, 11.0], 1.0, 4.0, 10.0).tolist()
    [1.0, 1.0, 2.0, 4.0, 4.0]
    """
    _check_method(method)
    u = np.clip(np.asarray(tau, dtype=np.float64) / duration, 0.0, 1.0)
    if method == "logarithmic":
        return f0 * (f1 / f0) ** u
    return f0 + (f1 - f0) * u


def sweep_phase(
    tau: ArrayLike, f0: float, f1: float, duration: float, method: SweepMethod = "logarithmic"
) -> NDArray[np.float64]:
    """Phase [rad] of the sweep, zero at tau = 0, the integral of 2 pi :func:`sweep_frequency`.

    Notes
    -----
    Within the sweep, with k = f1 / f0 and u = tau / D,

        logarithmic: phi = 2 pi f0 D (k^u - 1) / ln k,
        linear:      phi = 2 pi D (f0 u + (f1 - f0) u^2 / 2);

    before it the phase runs at f0, after it at f1, so it is continuous with continuous slope.
    """
    _check_method(method)
    tt = np.asarray(tau, dtype=np.float64)
    u = np.clip(tt / duration, 0.0, 1.0)
    if method == "logarithmic" and f1 != f0:
        ratio = f1 / f0
        inside = 2.0 * np.pi * f0 * duration * (ratio**u - 1.0) / math.log(ratio)
    else:
        inside = 2.0 * np.pi * duration * (f0 * u + 0.5 * (f1 - f0) * u**2)
    before = 2.0 * np.pi * f0 * np.minimum(tt, 0.0)
    after = 2.0 * np.pi * f1 * np.maximum(tt - duration, 0.0)
    return before + inside + after


def sine_sweep(
    sample_rate: float,
    *,
    f0: float,
    f1: float,
    duration: float,
    offset: float,
    amplitude: float,
    taper: float,
    method: SweepMethod = "logarithmic",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Constant-amplitude sine sweep about ``offset``, tapered from and to rest.

    Parameters
    ----------
    sample_rate : float
        Samples per second [Hz]; above twice the highest frequency.
    f0, f1 : float
        Start and end frequency of the sweep [Hz].
    duration : float
        Length of the sweep between the tapers [s].
    offset, amplitude : float
        Static level and amplitude of the sine [m].
    taper : float
        Raised-cosine fade-in (at f0) before and fade-out (at f1) after the sweep [s].
    method : {"logarithmic", "linear"}
        Frequency law (see :func:`sweep_frequency`).

    Returns
    -------
    t, x : ndarray
        Sample times [s] and values; x = r(t) (offset + amplitude sin(phi(t - taper))).
    """
    rate = require_sample_rate(sample_rate, max(f0, f1))
    if not (f0 > 0.0 and f1 > 0.0 and duration > 0.0 and taper > 0.0 and amplitude >= 0.0):
        raise SignalError("sweep frequencies, duration and taper must be positive")
    t = time_grid(duration + 2.0 * taper, rate)
    window = smooth_steps(
        t, [0.0, taper, taper + duration, duration + 2.0 * taper], [0.0, 1.0, 1.0, 0.0]
    )
    phase = sweep_phase(t - taper, f0, f1, duration, method)
    return t, window * (offset + amplitude * np.sin(phase)) + 0.0  # no -0.0 at rest


def _check_method(method: str) -> None:
    if method not in SWEEP_METHODS:
        raise SignalError(f"sweep method must be one of {', '.join(SWEEP_METHODS)}, got {method!r}")
