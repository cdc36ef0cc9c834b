"""Raised-cosine level changes and time grids."""

from __future__ import annotations

import numpy as np
import pytest

from rigdaq.errors import SignalError
from rigdaq.signals import smooth_steps, time_grid
from rigdaq.signals.ramps import require_sample_rate


def test_smooth_steps_is_the_raised_cosine_between_knots() -> None:
    t = np.linspace(0.0, 2.0, 201)
    y = smooth_steps(t, [0.0, 2.0], [1.0, 3.0])
    expected = 1.0 + 2.0 * 0.5 * (1.0 - np.cos(np.pi * t / 2.0))
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12)


def test_smooth_steps_holds_dwells_and_ends_exactly_on_levels() -> None:
    t = np.array([-1.0, 0.0, 1.0, 1.5, 2.0, 3.0, 9.0])
    y = smooth_steps(t, [0.0, 1.0, 2.0, 3.0], [0.0, 19819.6, 19819.6, -39639.0])
    assert y.tolist() == [0.0, 0.0, 19819.6, 19819.6, 19819.6, -39639.0, -39639.0]


def test_smooth_steps_equal_knot_times_make_a_step() -> None:
    y = smooth_steps([0.0, 0.5, 1.0], [0.0, 0.0, 1.0], [0.0, 5.0, 5.0])
    assert y.tolist() == [5.0, 5.0, 5.0]


def test_smooth_steps_slope_is_zero_at_knots_and_peaks_at_pi_over_two_mean() -> None:
    t = np.linspace(0.0, 1.0, 100001)
    y = smooth_steps(t, [0.0, 1.0], [0.0, 1.0])
    slope = np.gradient(y, t)
    assert abs(slope[0]) < 1e-4 and abs(slope[-1]) < 1e-4
    assert slope.max() == pytest.approx(np.pi / 2.0, rel=1e-6)


def test_smooth_steps_refuses_decreasing_knots() -> None:
    with pytest.raises(SignalError, match="non-decreasing"):
        smooth_steps([0.0], [1.0, 0.0], [0.0, 1.0])


def test_time_grid_ends_at_or_after_the_duration() -> None:
    assert time_grid(2.0, 2.0).tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    t = time_grid(1.1, 2.0)
    assert t[-1] == 1.5 and t[-2] < 1.1


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), 2.0])
def test_sample_rate_must_be_positive_and_above_nyquist(rate: float) -> None:
    with pytest.raises(SignalError, match="sample rate"):
        require_sample_rate(rate, 1.0)
