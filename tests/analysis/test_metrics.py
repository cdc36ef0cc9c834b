"""Tests of the validation metrics against Table 5.7 of Kat (2012) and the m%RE rules."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rigdaq.analysis.metrics import modified_re, relative_error, russell, sprague_geers
from rigdaq.errors import SignalError

# Schwer (2007) and Kat (2012) plot the analytical functions over 0 <= t <= 2 s.
T = np.linspace(0.0, 2.0, 2001)
E = np.exp
S = np.sin
PI = np.pi


def _ref_c(t: np.ndarray, tau: float) -> np.ndarray:
    # Reference C is a decaying sine that starts at t = tau (zero before it), as in Schwer (2007).
    shifted = t - tau
    return np.where(shifted >= 0.0, E(-shifted) * S(2 * PI * shifted), 0.0)


Fn = Callable[[np.ndarray], np.ndarray]
REFERENCE_A: Fn = lambda t: E(-t) * S(2 * PI * t)  # noqa: E731
REFERENCE_B: Fn = lambda t: (  # noqa: E731
    1 - E(-t / 0.1) - 0.6 * E(-t / 0.4) * S(5 * PI * t) + 0.01 * S(200 * PI * t)
)
REFERENCE_C: Fn = lambda t: _ref_c(t, 0.14)  # noqa: E731

TABLE_5_7: dict[str, tuple[Fn, Fn]] = {
    "1": (REFERENCE_A, lambda t: 0.8 * E(-t / 0.8) * S(2 * PI * t)),
    "2": (REFERENCE_A, lambda t: E(-t) * S(1.6 * PI * t)),
    "3": (REFERENCE_A, lambda t: 1.2 * E(-t / 1.2) * S(1.6 * PI * t)),
    "4": (REFERENCE_A, lambda t: 0.4 * E(-t / 1.2) * S(1.6 * PI * t)),
    "5": (REFERENCE_A, lambda t: 0.5 * E(-t) * S(1.6 * PI * t)),
    "6": (REFERENCE_A, lambda t: 0.6 * E(-t / 1.2) * S(1.6 * PI * t)),
    "7": (REFERENCE_A, lambda t: E(-t) * S(2 * PI * t) + 0.1 * E(-t) * S(30 * PI * t)),
    "8": (REFERENCE_A, lambda t: E(-t) * S(2 * PI * t) + 0.3 * E(-t) * S(30 * PI * t)),
    "9": (REFERENCE_B, lambda t: 1 - E(-t / 0.1) - 0.6 * E(-t / 0.3) * S(5 * PI * t)),
    "10": (REFERENCE_B, lambda t: 1 - E(-t / 0.1) - 0.6 * E(-t / 0.4) * S(4 * PI * t)),
    "11": (REFERENCE_B, lambda t: 0.6 - 0.6 * E(-t / 0.1) - 0.8 * E(-t / 0.3) * S(4 * PI * t)),
    "12": (REFERENCE_B, lambda t: 0.6 - 0.6 * E(-t / 0.3) - 0.3 * E(-t / 0.5) * S(3 * PI * t)),
    "13": (REFERENCE_B, lambda t: 0.3 - 0.3 * E(-t / 0.3) - 0.2 * E(-t / 0.5) * S(3 * PI * t)),
    "14": (
        REFERENCE_B,
        lambda t: 1 - E(-t / 0.1) - 0.5 * E(-t / 0.4) * S(5 * PI * t) - 0.25 * t,
    ),
    "15": (
        REFERENCE_B,
        lambda t: 1 - E(-t / 0.1) - 0.6 * E(-t / 0.4) * S(4 * PI * t) - 0.5 * t,
    ),
    "21a": (REFERENCE_C, lambda t: 1.2 * _ref_c(t, 0.14)),
    "21b": (REFERENCE_C, lambda t: 0.8 * _ref_c(t, 0.14)),
    "22a": (REFERENCE_C, lambda t: _ref_c(t, 0.24)),
    "22b": (REFERENCE_C, lambda t: _ref_c(t, 0.04)),
}


def _plain_sums(m: list[float], p: list[float]) -> tuple[float, float, float]:
    smm = spp = spm = 0.0
    for mi, pi in zip(m, p, strict=True):
        smm += mi * mi
        spp += pi * pi
        spm += pi * mi
    return smm, spp, spm


def _plain_sg(m: list[float], p: list[float]) -> tuple[float, float, float]:
    smm, spp, spm = _plain_sums(m, p)
    mag = math.sqrt(spp / smm) - 1.0
    phase = math.acos(max(-1.0, min(1.0, spm / math.sqrt(smm * spp)))) / math.pi
    return 100 * mag, 100 * phase, 100 * math.sqrt(mag**2 + phase**2)


def _plain_russell(m: list[float], p: list[float]) -> tuple[float, float, float]:
    smm, spp, spm = _plain_sums(m, p)
    r = (spp - smm) / math.sqrt(spp * smm)
    mag = math.copysign(math.log10(1 + abs(r)), r) if r != 0 else 0.0
    phase = math.acos(max(-1.0, min(1.0, spm / math.sqrt(smm * spp)))) / math.pi
    return 100 * mag, 100 * phase, 100 * math.sqrt(math.pi / 4 * (mag**2 + phase**2))


def _plain_mre(m: list[float], p: list[float], threshold: float = 100.0) -> tuple[float, float]:
    values = []
    for mi, pi in zip(m, p, strict=True):
        if mi == 0.0:
            values.append(0.0 if pi == 0.0 else threshold)
        else:
            values.append(min(abs((pi - mi) / mi) * 100.0, threshold))
    nonzero = [v for v in values if v != 0.0]
    mean = sum(nonzero) / len(nonzero) if nonzero else 0.0
    return mean, 100.0 * sum(v <= mean * (1 + 1e-9) for v in values) / len(values)


@pytest.mark.parametrize("case", sorted(TABLE_5_7))
def test_table_5_7_against_plain_computation(case: str) -> None:
    reference, prediction = TABLE_5_7[case]
    m, p = reference(T), prediction(T)
    ml, pl = m.tolist(), p.tolist()
    for metric, plain in ((sprague_geers, _plain_sg), (russell, _plain_russell)):
        result = metric(m, p)
        expected = plain(ml, pl)
        got = (result.magnitude, result.phase, result.comprehensive)
        # The plain arccos loses precision near 0; 1e-5 % absolute is far below any reported digit.
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-5)
    mean, p_mean = _plain_mre(ml, pl)
    result = modified_re(m, p)
    assert (result.mean, result.p_mean) == pytest.approx((mean, p_mean), rel=1e-9)


def test_scaled_prediction_gives_exact_magnitude() -> None:
    m = REFERENCE_C(T)
    up = sprague_geers(m, 1.2 * m)
    down = sprague_geers(m, 0.8 * m)
    assert up.magnitude == pytest.approx(20.0, rel=1e-12)
    assert down.magnitude == pytest.approx(-20.0, rel=1e-12)
    assert up.phase == pytest.approx(0.0, abs=1e-10)
    assert up.comprehensive == pytest.approx(20.0, rel=1e-12)
    r = russell(m, 1.2 * m)
    rme = (1.44 - 1.0) / 1.2
    assert r.magnitude == pytest.approx(100 * math.log10(1 + rme), rel=1e-12)
    assert r.phase == pytest.approx(0.0, abs=1e-10)


def test_pure_phase_shift_has_no_magnitude_error() -> None:
    m = REFERENCE_C(T)
    for tau in (0.04, 0.24):
        r = sprague_geers(m, _ref_c(T, tau))
        # The shifted copy holds the same energy up to the tail cut at t = 2 s (e^-3.5 ~ 3 %).
        assert abs(r.magnitude) < 1.0
        # A 0.1 s lag of a 1 Hz sine is 36 deg, i.e. P = 0.2; the decay lowers the correlation.
        assert 18.0 < r.phase < 25.0


def test_identical_signals_score_zero() -> None:
    m = REFERENCE_B(T)
    for metric in (sprague_geers, russell):
        r = metric(m, m)
        assert (r.magnitude, r.phase, r.comprehensive) == (0.0, 0.0, 0.0)
    mre = modified_re(m, m, level=10.0)
    assert (mre.mean, mre.p_mean, mre.p_level) == (0.0, 100.0, 100.0)


def test_opposite_sign_gives_full_phase_error() -> None:
    m = REFERENCE_A(T)
    assert sprague_geers(m, -m).phase == pytest.approx(100.0)


finite = st.floats(-1e6, 1e6, allow_nan=False).filter(lambda v: abs(v) > 1e-3)


@settings(max_examples=100, deadline=None)
@given(arrays(np.float64, st.integers(2, 50), elements=finite), st.floats(0.1, 10.0))
def test_magnitude_depends_only_on_scale(m: np.ndarray, scale: float) -> None:
    r = sprague_geers(m, scale * m)
    assert r.magnitude == pytest.approx(100 * (scale - 1), rel=1e-9, abs=1e-9)
    assert r.phase == pytest.approx(0.0, abs=1e-6)
    # Bias toward the measured history: swapping roles changes M but not P.
    swapped = sprague_geers(scale * m, m)
    assert swapped.magnitude == pytest.approx(100 * (1 / scale - 1), rel=1e-9, abs=1e-9)


def test_stacked_channels_match_one_by_one() -> None:
    m = np.stack([REFERENCE_A(T), REFERENCE_B(T)])
    p = np.stack([TABLE_5_7["3"][1](T), TABLE_5_7["9"][1](T)])
    stacked = sprague_geers(m, p)
    for i in range(2):
        single = sprague_geers(m[i], p[i])
        assert np.asarray(stacked.magnitude)[i] == pytest.approx(single.magnitude)
    mre = modified_re(m, p, level=10.0)
    assert np.asarray(mre.mean)[1] == pytest.approx(modified_re(m[1], p[1]).mean)


# --- m%RE preprocessing rules, one by one -------------------------------------------------------


def test_rule_nan_zero_over_zero_becomes_zero() -> None:
    re = relative_error([0.0, 1.0], [0.0, 1.1])
    assert re.tolist() == pytest.approx([0.0, 10.0])
    # The 0 is excluded from the mean but counted in P.
    result = modified_re([0.0, 1.0], [0.0, 1.1])
    assert result.mean == pytest.approx(10.0)
    assert result.p_mean == 100.0


def test_rule_inf_becomes_threshold() -> None:
    assert relative_error([0.0, 1.0], [-10.0, 1.0]).tolist() == [100.0, 0.0]
    assert relative_error([0.0], [5.0], threshold=50.0).tolist() == [50.0]


def test_rule_values_above_threshold_are_capped() -> None:
    re = relative_error([1.0, 1.0, 1.0], [3.0, 1.6, 1.2], threshold=50.0)
    assert re.tolist() == pytest.approx([50.0, 50.0, 20.0])
    assert modified_re([1.0, 1.0], [3.0, 3.0], threshold=50.0).mean == pytest.approx(50.0)


def test_rule_mean_excludes_zeros() -> None:
    result = modified_re([1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.3, 1.1])
    assert result.mean == pytest.approx(20.0)  # (30 + 10) / 2, not / 4
    assert result.p_mean == 75.0  # 0, 0, 10 at or below 20; 30 above


def test_rule_all_zero_errors() -> None:
    result = modified_re([0.0, 2.0], [0.0, 2.0])
    assert (result.mean, result.p_mean) == (0.0, 100.0)


def test_rule_uniform_error_counts_all_samples() -> None:
    m = REFERENCE_A(T)[1:]  # drop m(0) = 0
    result = modified_re(m, 1.2 * m)
    assert result.mean == pytest.approx(20.0)
    assert result.p_mean == 100.0
    rng = np.random.default_rng(3)
    m = rng.uniform(1.0, 1e4, 10_001) * rng.choice([-1.0, 1.0], 10_001)
    assert modified_re(m, 1.2 * m).p_mean == 100.0
    assert modified_re(m, 0.8 * m, level=20.0).p_level == 100.0


def test_rule_noise_floor_zeroes_small_measured_values() -> None:
    m = [5.0, -20.0, 1000.0]
    p = [-10.0, 0.0, 1100.0]
    without = relative_error(m, p)
    assert without.tolist() == pytest.approx([100.0, 100.0, 10.0])
    floored = relative_error(m, p, noise_floor=25.0)
    assert floored.tolist() == pytest.approx([100.0, 0.0, 10.0])


def test_level_gives_m_re_s() -> None:
    result = modified_re([1.0] * 4, [1.05, 1.1, 1.2, 1.0], level=10.0)
    assert result.level == 10.0
    assert result.p_level == 75.0
    assert "m%REs = 10% P(75%)" in str(result)


@pytest.mark.parametrize("level", [100.0, 150.0, -1.0, float("nan")])
def test_level_must_be_below_threshold(level: float) -> None:
    with pytest.raises(SignalError, match="level"):
        modified_re([1.0], [1.0], level=level)


def test_input_validation() -> None:
    with pytest.raises(SignalError, match="shape"):
        sprague_geers([1.0, 2.0], [1.0])
    with pytest.raises(SignalError, match="finite"):
        modified_re([1.0, float("nan")], [1.0, 1.0])
    with pytest.raises(SignalError, match="all-zero"):
        russell([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(SignalError, match="threshold"):
        modified_re([1.0], [1.0], threshold=0.0)
    with pytest.raises(SignalError, match="noise_floor"):
        modified_re([1.0], [1.0], noise_floor=-1.0)
    with pytest.raises(SignalError, match="at least one"):
        modified_re([], [])


def test_small_absolute_error_near_zero_is_exposed_by_m_re() -> None:
    # Digest 7: S&G barely sees -10 N predicted for 0 N measured; m%RE does.
    m = np.concatenate([np.zeros(100), np.full(100, -40_000.0)])
    p = m.copy()
    p[:100] = -10.0
    assert abs(sprague_geers(m, p).comprehensive) < 0.01
    result = modified_re(m, p, level=10.0)
    assert result.mean == 100.0
    assert result.p_level == 50.0
