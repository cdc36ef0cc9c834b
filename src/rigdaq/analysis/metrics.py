"""Validation metrics of Kat (2012) ch. 5: Sprague & Geers, Russell and the modified %RE.

All three compare a measured history ``m`` with a predicted history ``p`` of the same shape and
report in percent. Sums run over the last axis, so a stack of channels (for example the six cell
forces of a 6clc) is scored in one call; one-dimensional input gives plain floats.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rigdaq.errors import SignalError

FloatArray = npt.NDArray[np.float64]
Value = float | FloatArray

#: Relative tolerance of the "at or below" comparisons of m%RE: a uniform 20 % error gives
#: |%RE| values a few ulp either side of 20, and all of them must count as at or below the mean.
AT_OR_BELOW_RTOL = 1e-9


@dataclass(frozen=True)
class ComparisonResult:
    """Magnitude, phase and comprehensive error of a S&G or Russell comparison, in percent."""

    magnitude: Value
    phase: Value
    comprehensive: Value


@dataclass(frozen=True)
class ModifiedREResult:
    """The modified %RE of Kat (2012), Table 5.6, in percent.

    ``mean`` with ``p_mean`` is m%REm; ``level`` with ``p_level`` is m%REs (None without a level).
    """

    mean: Value
    p_mean: Value
    threshold: float
    level: float | None = None
    p_level: Value | None = None

    def __str__(self) -> str:
        text = f"m%REm = {_fmt(self.mean)}% P({_fmt(self.p_mean)}%)"
        if self.level is not None and self.p_level is not None:
            text += f", m%REs = {self.level:g}% P({_fmt(self.p_level)}%)"
        return text


def _fmt(value: Value) -> str:
    return f"{value:.4g}" if np.ndim(value) == 0 else np.array2string(np.asarray(value))


def _pair(measured: npt.ArrayLike, predicted: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    m = np.asarray(measured, dtype=np.float64)
    p = np.asarray(predicted, dtype=np.float64)
    if m.shape != p.shape:
        raise SignalError(f"measured shape {m.shape} and predicted shape {p.shape} differ")
    if m.ndim == 0 or m.shape[-1] == 0:
        raise SignalError("measured and predicted must hold at least one sample")
    if not (_all_finite(m) and _all_finite(p)):
        raise SignalError("measured and predicted must be finite (NaN or Inf in the input)")
    return m, p


def _all_finite(values: FloatArray) -> bool:
    # One summing pass finds any NaN or Inf; only an overflowing sum needs the elementwise test.
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(np.sum(values)):
            return True
    return bool(np.isfinite(values).all())


def _out(value: FloatArray) -> Value:
    return float(value) if value.ndim == 0 else value


def _sums(m: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    smm = np.einsum("...i,...i->...", m, m)
    spp = np.einsum("...i,...i->...", p, p)
    if np.any(smm == 0.0) or np.any(spp == 0.0):
        raise SignalError("S&G and Russell are undefined for an all-zero signal")
    return smm, spp


def _phase(m: FloatArray, p: FloatArray, smm: FloatArray, spp: FloatArray) -> FloatArray:
    # arccos of the cosine loses half the digits near 0 (a scaled copy would score ~1e-6 %).
    # With unit vectors u, w the angle is 2 asin(|u - w| / 2), exact there.
    difference = m * (1.0 / np.sqrt(smm))[..., np.newaxis]
    difference -= p * (1.0 / np.sqrt(spp))[..., np.newaxis]
    half_chord = np.sqrt(np.einsum("...i,...i->...", difference, difference)) / 2.0
    return 2.0 * np.arcsin(np.minimum(half_chord, 1.0)) / np.pi


def sprague_geers(measured: npt.ArrayLike, predicted: npt.ArrayLike) -> ComparisonResult:
    """Sprague & Geers (2006) magnitude, phase and comprehensive error in percent.

    Parameters
    ----------
    measured, predicted : array_like
        Histories of the same shape, samples along the last axis, equally spaced.

    Returns
    -------
    ComparisonResult
        ``magnitude`` M_SG, ``phase`` P_SG, ``comprehensive`` C_SG, each x 100.

    Raises
    ------
    SignalError
        Shapes differ, input is empty or not finite, or a signal is all zero.

    Notes
    -----
    Kat (2012), ch. 5 (digest section 7), with sums over the N samples (the sample interval
    cancels in every ratio):

    .. math::

        M_{SG} = \\sqrt{\\sum p^2 / \\sum m^2} - 1, \\quad
        P_{SG} = \\frac{1}{\\pi}\\arccos\\frac{\\sum p m}{\\sqrt{\\sum p^2 \\sum m^2}}, \\quad
        C_{SG} = \\sqrt{M_{SG}^2 + P_{SG}^2}.

    This is the square-root form: a prediction 1.2 m scores M = 20 %, not the 44 % of the
    variance-ratio variant. The magnitude is blind to phase and the phase to magnitude. The
    phase is evaluated as the angle between the two histories, 2 asin(|m^ - p^| / 2) with m^,
    p^ scaled to unit length: the same angle as the arccos, without its loss of precision
    near zero.

    Examples
    --------
    >>> r = sprague_geers([1.0, -2.0, 3.0], [1.2, -2.4, 3.6])
    >>> round(r.magnitude, 9), round(r.phase, 9)
    (20.0, 0.0)
    """
    m, p = _pair(measured, predicted)
    smm, spp = _sums(m, p)
    magnitude = np.sqrt(spp / smm) - 1.0
    phase = _phase(m, p, smm, spp)
    comprehensive = np.hypot(magnitude, phase)
    return ComparisonResult(
        _out(100.0 * magnitude), _out(100.0 * phase), _out(100.0 * comprehensive)
    )


def russell(measured: npt.ArrayLike, predicted: npt.ArrayLike) -> ComparisonResult:
    """Russell (1997) magnitude, phase and comprehensive error in percent.

    Parameters
    ----------
    measured, predicted : array_like
        Histories of the same shape, samples along the last axis, equally spaced.

    Returns
    -------
    ComparisonResult
        ``magnitude`` M_R, ``phase`` P_R, ``comprehensive`` C_R, each x 100.

    Raises
    ------
    SignalError
        Shapes differ, input is empty or not finite, or a signal is all zero.

    Notes
    -----
    Kat (2012), ch. 5 (digest section 7):

    .. math::

        r = \\frac{\\sum p^2 - \\sum m^2}{\\sqrt{\\sum p^2 \\sum m^2}}, \\quad
        M_R = \\operatorname{sign}(r)\\log_{10}(1 + |r|), \\quad
        P_R = \\frac{1}{\\pi}\\arccos\\frac{\\sum p m}{\\sqrt{\\sum p^2 \\sum m^2}}, \\quad
        C_R = \\sqrt{\\tfrac{\\pi}{4}(M_R^2 + P_R^2)}.
    """
    m, p = _pair(measured, predicted)
    smm, spp = _sums(m, p)
    relative = (spp - smm) / np.sqrt(spp * smm)
    magnitude = np.sign(relative) * np.log10(1.0 + np.abs(relative))
    phase = _phase(m, p, smm, spp)
    comprehensive = np.sqrt(np.pi / 4.0 * (magnitude**2 + phase**2))
    return ComparisonResult(
        _out(100.0 * magnitude), _out(100.0 * phase), _out(100.0 * comprehensive)
    )


def relative_error(
    measured: npt.ArrayLike,
    predicted: npt.ArrayLike,
    threshold: float = 100.0,
    noise_floor: float = 0.0,
) -> FloatArray:
    """Preprocessed |%RE| per sample (Kat (2012) Eq 5.2 and Table 5.6), in percent.

    Parameters
    ----------
    measured, predicted : array_like
        Histories of the same shape.
    threshold : float
        %RE threshold in percent (> 0); Inf and larger values are set to it.
    noise_floor : float
        Measured values with magnitude below this are set to 0 first (the thesis used 25 N).

    Returns
    -------
    numpy.ndarray
        |%RE| with the rules applied, same shape as the input.

    Notes
    -----
    %RE = (p - m) / m x 100 (Eq 5.2), taken as a magnitude. Rules of Table 5.6, in order:
    measured |m| < noise floor -> m = 0; 0/0 (NaN) -> 0; p != 0 over m = 0 (Inf) -> threshold;
    any value above the threshold -> threshold. No tanh bounding (Eq 5.3): it distorts the
    error. Non-finite *input* is refused rather than scored as zero error.
    """
    m, p = _pair(measured, predicted)
    threshold = _check_threshold(threshold)
    if not (np.isfinite(noise_floor) and noise_floor >= 0.0):
        raise SignalError(f"noise_floor must be finite and >= 0, got {noise_floor!r}")
    m_abs = np.abs(m)
    re = np.subtract(p, m)
    if noise_floor > 0.0:
        floored = m_abs < noise_floor
        m_abs[floored] = 0.0
        re[floored] = p[floored]  # p - 0
    np.abs(re, out=re)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        np.divide(re, m_abs, out=re)
        re *= 100.0
        np.minimum(re, threshold, out=re)  # Inf (p != 0 over m = 0) and large values
    re[np.isnan(re)] = 0.0  # 0 / 0
    return re


def _check_threshold(threshold: float) -> float:
    threshold = float(threshold)
    if not (np.isfinite(threshold) and threshold > 0.0):
        raise SignalError(f"threshold must be a finite percentage > 0, got {threshold!r}")
    return threshold


def _percent_at_or_below(values: FloatArray, limit: FloatArray | float) -> FloatArray:
    bound = np.asarray(limit, dtype=np.float64)[..., np.newaxis] * (1.0 + AT_OR_BELOW_RTOL)
    count = np.count_nonzero(values <= bound, axis=-1)
    return 100.0 * count / values.shape[-1]


def modified_re(
    measured: npt.ArrayLike,
    predicted: npt.ArrayLike,
    threshold: float = 100.0,
    level: float | None = None,
    noise_floor: float = 0.0,
) -> ModifiedREResult:
    """Modified %RE of Kat (2012), Table 5.6: m%REm and, with a level, m%REs, in percent.

    Parameters
    ----------
    measured, predicted : array_like
        Histories of the same shape, samples along the last axis.
    threshold : float
        %RE threshold in percent (default 100). Compare models only at the same threshold.
    level : float, optional
        The specified level x of m%REs, in percent, 0 <= level < threshold.
    noise_floor : float
        Measured values with magnitude below this are set to 0 before scoring.

    Returns
    -------
    ModifiedREResult
        ``mean`` (m%REm), ``p_mean``, and ``level``/``p_level`` (m%REs) when a level is given.

    Raises
    ------
    SignalError
        Bad shapes or non-finite input, threshold <= 0, or a level not below the threshold.

    Notes
    -----
    With e = |%RE| preprocessed by :func:`relative_error`:
    m%REm = mean of the non-zero e (0 when every e is 0), P = percentage of *all* e (zeros
    included) at or below that mean; m%REs = the level x with P = percentage of e at or below x.
    "At or below" allows a relative tolerance of ``AT_OR_BELOW_RTOL`` so that a uniform error
    counts 100 %. Reported as "m%REm = 15% P(55%)".

    Examples
    --------
    >>> print(modified_re([1.0, 2.0, 4.0], [1.2, 2.4, 4.8], level=10.0))
    m%REm = 20% P(100%), m%REs = 10% P(0%)
    """
    if level is not None:
        level = float(level)
        limit = _check_threshold(threshold)
        if not (np.isfinite(level) and 0.0 <= level < limit):
            raise SignalError(
                f"level must satisfy 0 <= level < threshold ({limit:g}), got {level!r}"
            )
    re = relative_error(measured, predicted, threshold, noise_floor)
    nonzero = np.count_nonzero(re, axis=-1)
    total = re.sum(axis=-1)
    mean = np.divide(total, nonzero, out=np.zeros_like(total), where=nonzero > 0)
    p_mean = _percent_at_or_below(re, mean)
    p_level = None if level is None else _out(_percent_at_or_below(re, level))
    return ModifiedREResult(_out(mean), _out(p_mean), float(threshold), level, p_level)


def all_metrics(
    measured: npt.ArrayLike,
    predicted: npt.ArrayLike,
    noise_floor: float = 25.0,
    level: float = 10.0,
    threshold: float = 100.0,
) -> dict[str, float]:
    """Every metric of Kat (2012) Ch 5 in percent, as one flat dict.

    Keys: ``sg_magnitude``, ``sg_phase``, ``sg_comprehensive``, ``russell_*`` likewise,
    ``mre_mean`` and ``mre_p_mean`` (m%REm with P), ``mre_level`` and ``mre_p_level`` (m%REs at
    ``level`` with P); m%RE at ``threshold`` (default 100 %) with measured |F| below
    ``noise_floor`` set to 0 (the thesis used 25 N).
    """
    sg = sprague_geers(measured, predicted)
    ru = russell(measured, predicted)
    re = modified_re(measured, predicted, threshold, level, noise_floor)
    values = {
        "sg_magnitude": sg.magnitude,
        "sg_phase": sg.phase,
        "sg_comprehensive": sg.comprehensive,
        "russell_magnitude": ru.magnitude,
        "russell_phase": ru.phase,
        "russell_comprehensive": ru.comprehensive,
        "mre_mean": re.mean,
        "mre_p_mean": re.p_mean,
        "mre_level": level,
        "mre_p_level": np.nan if re.p_level is None else re.p_level,
    }
    return {k: float(np.asarray(v)) for k, v in values.items()}
