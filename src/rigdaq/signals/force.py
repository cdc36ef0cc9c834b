"""Force signals for calibrating uni-axial cells: shakedown sine and calibration load history.

Kat (2012), Appendix A.1 (digest section 1): a sine of amplitude 22,300 N about a mean of
-22,300 N at 0.5 Hz for about 70 cycles, then a hand-made load history from -39,639 N to
+19,819.6 N.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import SignalError
from rigdaq.signals.displacement import Block, sine_blocks
from rigdaq.signals.ramps import require_sample_rate, smooth_steps, time_grid

__all__ = ["history_knots", "level_history", "shakedown_sine"]


def shakedown_sine(
    sample_rate: float,
    *,
    mean: float = -22_300.0,
    amplitude: float = 22_300.0,
    frequency: float = 0.5,
    cycles: int = 70,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Shakedown sine: F = mean + amplitude cos(2 pi f t) for whole cycles [N].

    With ``amplitude == -mean`` (the thesis's values) every cycle runs from 0 to 2 mean and
    back: F = 2 mean sin^2(pi f t), at rest (F = 0, dF/dt = 0) at both ends without a taper.

    Examples
    --------
    >>> t, f = shakedown_sine(8.0, cycles=1)
    >>> float(f[0]), float(f.min()), float(f[-1])
    (0.0, -44600.0, 0.0)
    """
    return sine_blocks(
        [Block(mean, amplitude, cycles)],
        frequency,
        sample_rate,
        taper=0.0,
        transition=0.0,
        phase=math.pi / 2.0,
    )


def history_knots(
    levels: Sequence[tuple[float, float]], rate: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Knot times and values of a level history (for :func:`smooth_steps`).

    Starting from 0 at t = 0, each ``(level, dwell)`` is reached by a ramp lasting
    ``|level - previous| / rate`` and then held for ``dwell`` seconds.
    """
    times = [0.0]
    values = [0.0]
    for level, dwell in levels:
        times.append(times[-1] + abs(level - values[-1]) / rate)
        values.append(level)
        times.append(times[-1] + dwell)
        values.append(level)
    return np.array(times), np.array(values)


def level_history(
    levels: Sequence[tuple[float, float]], rate: float, sample_rate: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Load history through levels with dwells, joined by raised-cosine ramps.

    Parameters
    ----------
    levels : sequence of (level, dwell)
        Levels in order, starting from 0 [N or m], each held for ``dwell`` [s]; the last level
        must be 0 so the history ends at rest.
    rate : float
        Mean rate of change during a ramp [unit/s]; the peak rate is pi/2 times it.
    sample_rate : float
        Samples per second [Hz].

    Returns
    -------
    t, y : ndarray
        Sample times [s] and values. Every sample within a dwell equals its level exactly.

    Examples
    --------
    >>> t, y = level_history([(-10.0, 1.0), (0.0, 0.0)], 10.0, 4.0)
    >>> float(y.min()), float(y[-1]), float(t[-1])
    (-10.0, 0.0, 3.0)
    """
    _check_levels(levels, rate)
    knot_t, knot_y = history_knots(levels, rate)
    t = time_grid(float(knot_t[-1]), require_sample_rate(sample_rate, 0.0))
    return t, smooth_steps(t, knot_t, knot_y)


def _check_levels(levels: Sequence[tuple[float, float]], rate: float) -> None:
    if not levels:
        raise SignalError("a level history needs at least one level")
    if not (math.isfinite(rate) and rate > 0.0):
        raise SignalError(f"ramp rate must be positive, got {rate!r}")
    if any(not math.isfinite(level) or not dwell >= 0.0 for level, dwell in levels):
        raise SignalError("every level must be finite and every dwell non-negative")
    if levels[-1][0] != 0.0:
        raise SignalError(
            f"the last level must be 0 so the history ends at rest, got {levels[-1][0]!r}"
        )
