"""Band-limited random signals 3, 4 and 5 (Kat (2012) Ch 2 2.1, digest section 3)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.errors import SignalError
from rigdaq.signals import band_limited_random, displacement_signal, rms_about_zero, unit_noise
from rigdaq.signals.bandlimited import Sign

RATE = 20.0
RMS = {3: 0.0192, 4: 0.0169, 5: 0.023}


@pytest.mark.parametrize("number", [3, 4, 5])
def test_rms_about_zero_matches_the_thesis_to_a_tenth_of_a_millimetre(number: int) -> None:
    _, x = displacement_signal(number, RATE)
    assert abs(rms_about_zero(x) - RMS[number]) < 1e-4
    assert rms_about_zero(x) == pytest.approx(RMS[number], rel=1e-12)


def test_sign_constraints() -> None:
    assert displacement_signal(3, RATE)[1].max() <= 0.0
    both = displacement_signal(4, RATE)[1]
    assert both.min() < -0.02 and both.max() > 0.02
    assert displacement_signal(5, RATE)[1].min() >= 0.0


@pytest.mark.parametrize("number", [3, 4, 5])
def test_power_above_the_bandwidth_is_negligible(
    number: int, power_fraction_above: Callable[..., float]
) -> None:
    t, x = displacement_signal(number, RATE)
    # Only the tapers leak, by about 1/taper = 0.1 Hz: under 0.1% above 0.6 Hz, 1e-5 above 0.7.
    assert power_fraction_above(t, x, 0.6) < 1e-3
    assert power_fraction_above(t, x, 0.7) < 1e-5


def test_untapered_noise_has_exactly_no_power_above_the_bandwidth() -> None:
    g = unit_noise(100.0, 10.0, 0.6, seed=1)[:-1]
    power = np.abs(np.fft.rfft(g)) ** 2
    freqs = np.fft.rfftfreq(g.size, 0.1)
    assert power[freqs > 0.6].sum() < 1e-20 * power.sum()
    assert g.mean() == pytest.approx(0.0, abs=1e-12) and g.std() == pytest.approx(1.0)


@pytest.mark.parametrize("number", [3, 4, 5])
def test_random_signals_start_and_end_at_rest(
    number: int, assert_at_rest: Callable[..., None]
) -> None:
    assert_at_rest(*displacement_signal(number, RATE))


def test_same_seed_same_signal_different_seed_different() -> None:
    a = displacement_signal(3, RATE, seed=7)[1]
    b = displacement_signal(3, RATE, seed=7)[1]
    c = displacement_signal(3, RATE, seed=8)[1]
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.005


def test_signals_sharing_a_seed_draw_independent_noise() -> None:
    x3 = displacement_signal(3, RATE)[1]
    x5 = displacement_signal(5, RATE)[1]
    assert abs(np.corrcoef(x3, -x5)[0, 1]) < 0.2


def test_one_seed_is_one_signal_at_any_sample_rate() -> None:
    slow = displacement_signal(4, 10.0)[1]
    fast = displacement_signal(4, 40.0)[1]
    np.testing.assert_allclose(fast[::4], slow, rtol=0, atol=5e-5)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    sign=st.sampled_from(["compression", "extension", "both"]),
    rms=st.floats(0.001, 0.05),
)
def test_any_seed_keeps_rms_sign_and_rest(seed: int, sign: Sign, rms: float) -> None:
    _, x = band_limited_random(
        120.0,
        5.0,
        bandwidth=0.6,
        rms=rms,
        sign=sign,
        seed=seed,
        taper=10.0,
        offset_std=-0.5,
    )
    assert abs(rms_about_zero(x) - rms) < 1e-4
    if sign == "compression":
        assert x.max() <= 0.0
    elif sign == "extension":
        assert x.min() >= 0.0
    else:
        assert x.min() < 0.0 < x.max()
    assert x[0] == 0.0 and x[-1] == 0.0


def test_fractional_sample_counts_are_refused() -> None:
    with pytest.raises(SignalError, match="whole number of samples"):
        band_limited_random(10.05, 3.0, bandwidth=0.6, rms=0.01, sign="both", seed=0, taper=1.0)


def test_an_offset_that_leaves_one_sign_is_refused() -> None:
    with pytest.raises(SignalError, match="offset_std"):
        band_limited_random(
            60.0, 5.0, bandwidth=0.6, rms=0.01, sign="both", seed=0, taper=5.0, offset_std=-20.0
        )


def test_a_rate_below_twice_the_bandwidth_is_refused() -> None:
    with pytest.raises(SignalError, match="too low"):
        band_limited_random(60.0, 1.0, bandwidth=0.6, rms=0.01, sign="both", seed=0, taper=5.0)


@settings(max_examples=50, deadline=None)
@given(number=st.sampled_from([3, 4, 5]), seed=st.integers(0, 2**63 - 1))
def test_any_seed_keeps_the_library_signals_properties(number: int, seed: int) -> None:
    _, x = displacement_signal(number, 5.0, seed=seed)
    assert abs(rms_about_zero(x) - RMS[number]) < 1e-4
    assert {3: x.max() <= 0.0, 4: x.min() < 0.0 < x.max(), 5: x.min() >= 0.0}[number]
