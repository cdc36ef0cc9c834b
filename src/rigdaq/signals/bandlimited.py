"""Band-limited random displacement: signals 3, 4 and 5 of Kat (2012) (digest section 3).

How :func:`band_limited_random` builds a signal: with g the unit noise of :func:`unit_noise` and
r(t) the raised-cosine window (0 at both ends, 1 between the tapers),

    x(t) = A r(t) (g(t) - c),

c = max g (compression), min g (extension) or -offset_std (both), so g - c has the required
sign at every sample and the positive factors A and r keep it. A is then set so that
sqrt(mean(x^2)) equals ``rms`` exactly. g has no power above the bandwidth; the window
r spreads it by about 1/taper, so the tapers keep the bandlimit approximately (the tests
bound the power above the bandwidth).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import SignalError
from rigdaq.signals.ramps import require_sample_rate, smooth_steps

__all__ = ["SIGNS", "Sign", "band_limited_random", "rms_about_zero", "unit_noise"]

Sign = Literal["compression", "both", "extension"]
SIGNS: tuple[Sign, ...] = ("compression", "both", "extension")


def rms_about_zero(x: NDArray[np.float64]) -> float:
    """Root mean square about zero, sqrt(mean(x^2)) over every sample (not about the mean).

    Examples
    --------
    >>> rms_about_zero(np.array([-3.0, -4.0]))
    3.5355339059327378
    """
    return float(np.sqrt(np.mean(np.square(x))))


def unit_noise(
    duration: float, sample_rate: float, bandwidth: float, seed: int, stream: int = 0
) -> NDArray[np.float64]:
    """Zero-mean, unit-variance Gaussian noise with no power above ``bandwidth``, periodic in D.

    Returns the samples at k / sample_rate for k = 0..D fs (the last one repeats the first).

    Notes
    -----
    The noise is the Fourier series g(t) = sum_k Re(c_k exp(2 pi i k t / D)) over the harmonics
    k = 1..K with K = floor(bandwidth D), with c_k complex standard normal drawn from numpy's
    PCG64 seeded with ``[seed, stream]``: a flat spectrum from 1/D up to ``bandwidth`` and
    exactly zero above it. The coefficients do not depend on the sample rate, so one seed gives
    one continuous signal sampled at any rate. It is scaled to unit standard deviation.
    """
    n = _whole_samples(duration, sample_rate)
    harmonics = math.floor(bandwidth * duration + 1e-9)
    if harmonics < 1:
        raise SignalError(f"duration {duration:g} s holds no harmonic below {bandwidth:g} Hz")
    rng = np.random.default_rng([seed, stream])
    spectrum = np.zeros(n // 2 + 1, dtype=np.complex128)
    spectrum[1 : harmonics + 1] = rng.standard_normal(harmonics) + 1j * rng.standard_normal(
        harmonics
    )
    g = np.fft.irfft(spectrum, n)
    g /= np.std(g)
    return np.append(g, g[0])


def band_limited_random(
    duration: float,
    sample_rate: float,
    *,
    bandwidth: float,
    rms: float,
    sign: Sign,
    seed: int,
    taper: float,
    offset_std: float = 0.0,
    stream: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Band-limited random signal with an exact rms about zero and a sign constraint.

    Parameters
    ----------
    duration : float
        Length of the whole signal, tapers included [s]; ``duration * sample_rate`` must be a
        whole number.
    sample_rate : float
        Samples per second [Hz]; above twice the bandwidth.
    bandwidth : float
        Highest frequency of the noise [Hz] (0.6 Hz in Kat (2012)).
    rms : float
        Target root mean square about zero over the whole signal [m].
    sign : {"compression", "both", "extension"}
        "compression": x <= 0 everywhere, "extension": x >= 0, "both": both signs occur.
    seed : int
        Seed of the noise; the same seed and stream give the same signal.
    taper : float
        Length of the raised-cosine fade-in and fade-out [s].
    offset_std : float
        For ``sign="both"`` only: mean of the untapered signal in standard deviations of its
        random part (negative: towards compression).
    stream : int
        Second seed word, so that signals sharing a seed draw independent noise.

    Returns
    -------
    t, x : ndarray
        Sample times [s] and displacement [m].

    How the signal is built (the sign constraint, the exact rms) is in the module docstring.
    """
    rate = require_sample_rate(sample_rate, bandwidth)
    _check_random(duration, bandwidth, rms, sign, taper)
    g = unit_noise(duration, rate, bandwidth, seed, stream)
    t = np.arange(g.size, dtype=np.float64) / rate
    window = smooth_steps(t, [0.0, taper, duration - taper, duration], [0.0, 1.0, 1.0, 0.0])
    core = window * (g - _sign_shift(g, sign, offset_std))
    x = core * (rms / rms_about_zero(core)) + 0.0  # + 0.0 turns -0.0 into 0.0
    if sign == "both" and not (x.min() < 0.0 < x.max()):
        raise SignalError(
            f"offset_std {offset_std:g} leaves the 'both' signal on one side of zero; use a value"
            f" between {-g.max():.3g} and {-g.min():.3g}"
        )
    return t, x


def _sign_shift(g: NDArray[np.float64], sign: Sign, offset_std: float) -> float:
    if sign == "compression":
        return float(g.max())
    if sign == "extension":
        return float(g.min())
    return -offset_std


def _check_random(duration: float, bandwidth: float, rms: float, sign: str, taper: float) -> None:
    if sign not in SIGNS:
        raise SignalError(f"sign must be one of {', '.join(SIGNS)}, got {sign!r}")
    if not (bandwidth > 0.0 and rms > 0.0):
        raise SignalError("bandwidth and rms must be positive")
    if not 0.0 < taper <= duration / 2.0:
        raise SignalError(f"taper {taper!r} s must be positive and at most half of {duration!r} s")


def _whole_samples(duration: float, sample_rate: float) -> int:
    exact = duration * sample_rate
    n = round(exact)
    if n < 2 or abs(exact - n) > 1e-6 * max(1.0, exact):
        raise SignalError(
            f"a random signal needs a whole number of samples: {duration:g} s at"
            f" {sample_rate:g} Hz gives {exact:g}"
        )
    return n
