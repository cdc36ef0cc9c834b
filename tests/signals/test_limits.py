"""Refusing a signal before motion when it breaks the rig's stroke, velocity or acceleration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.errors import SignalError
from rigdaq.signals import LimitViolation, check_limits, finite_differences, make_signal

LIMITS = {"stroke": (-0.06, 0.06), "max_velocity": 0.5, "max_acceleration": 5.0}


def test_library_displacement_signals_pass_the_default_rig_limits() -> None:
    for name in ("1", "1m", "2", "3", "4", "5", "sine-0.05", "sine-0.5", "sweep"):
        t, x = make_signal(name, 200.0)
        peaks = check_limits(t, x, **LIMITS, name=name)  # type: ignore[arg-type]
        assert peaks.minimum >= -0.06 and peaks.maximum <= 0.06


def test_stroke_refusal_names_the_time_and_value() -> None:
    t, x = make_signal("1", 100.0)
    with pytest.raises(LimitViolation) as info:
        check_limits(t, x, stroke=(-0.035, 0.01), max_velocity=1.0, max_acceleration=10.0, name="1")
    error = info.value
    first = int(np.argmax(x < -0.035))
    assert error.limit == "stroke minimum"
    assert error.time == t[first] and error.value == x[first] and error.bound == -0.035
    assert f"t = {t[first]:.4f} s" in str(error) and "'1'" in str(error)
    assert isinstance(error, SignalError)


def test_stroke_refusal_reports_the_earliest_breach_of_either_end() -> None:
    t = np.arange(5.0)
    x = np.array([0.0, 0.2, -0.2, 0.0, 0.0])
    with pytest.raises(LimitViolation, match="stroke maximum") as info:
        check_limits(t, x, stroke=(-0.1, 0.1), max_velocity=math.inf, max_acceleration=math.inf)
    assert info.value.time == 1.0 and info.value.value == 0.2


def test_velocity_refusal() -> None:
    t, x = make_signal("sine-0.5", 200.0)
    with pytest.raises(LimitViolation, match="velocity") as info:
        check_limits(t, x, stroke=(-1.0, 1.0), max_velocity=0.04, max_acceleration=math.inf)
    assert abs(info.value.value) > 0.04 and info.value.limit == "velocity"
    assert "m/s" in str(info.value)


def test_acceleration_refusal_on_the_sweep_top_end() -> None:
    t, x = make_signal("sweep", 200.0)
    with pytest.raises(LimitViolation, match="acceleration") as info:
        check_limits(t, x, stroke=(-1.0, 1.0), max_velocity=10.0, max_acceleration=1.0)
    assert info.value.time > 200.0  # high frequencies come late in the sweep
    assert "m/s^2" in str(info.value)


def test_force_signals_checked_with_units_of_newtons() -> None:
    t, f = make_signal("calibration", 100.0)
    with pytest.raises(LimitViolation, match="N beyond") as info:
        check_limits(
            t, f, stroke=(-30_000.0, 30_000.0), max_velocity=1e5, max_acceleration=1e6, unit="N"
        )
    assert info.value.value < -30_000.0


@settings(max_examples=50, deadline=None)
@given(
    amplitude=st.floats(0.001, 0.1),
    frequency=st.floats(0.05, 4.0),
)
def test_finite_differences_of_a_sine_within_their_stated_error(
    amplitude: float, frequency: float
) -> None:
    rate = 200.0
    t = np.arange(0.0, 2.0 / frequency, 1.0 / rate)
    w = 2 * np.pi * frequency
    v, a = finite_differences(t, amplitude * np.sin(w * t))
    bound = 1.01 * (w / rate) ** 2 / 6  # 1% for the rounding of the arange grid
    inner = slice(1, -1)
    np.testing.assert_allclose(
        v[inner], amplitude * w * np.cos(w * t[inner]), rtol=0, atol=amplitude * w * bound + 1e-15
    )
    np.testing.assert_allclose(
        a[inner],
        -amplitude * w**2 * np.sin(w * t[inner]),
        rtol=0,
        atol=amplitude * w**2 * bound + 1e-15,
    )


def test_finite_differences_on_an_uneven_grid_are_exact_for_quadratics() -> None:
    t = np.array([0.0, 0.1, 0.3, 0.35, 0.8])
    v, a = finite_differences(t, 3.0 * t**2)
    np.testing.assert_allclose(a, 6.0, rtol=1e-12)
    np.testing.assert_allclose(v[1:-1], 6.0 * t[1:-1], rtol=1e-12)


@pytest.mark.parametrize(
    ("t", "x", "match"),
    [
        ([0.0, 1.0, 1.0], [0.0, 0.0, 0.0], "increasing"),
        ([0.0, 1.0], [0.0], "same length"),
        ([0.0, 1.0, 2.0], [0.0, float("nan"), 0.0], "non-finite"),
    ],
)
def test_malformed_signals_are_refused(t: list[float], x: list[float], match: str) -> None:
    with pytest.raises(SignalError, match=match):
        check_limits(t, x, **LIMITS)  # type: ignore[arg-type]


def test_unordered_limits_are_refused() -> None:
    with pytest.raises(SignalError, match="stroke min < max"):
        check_limits(
            [0.0, 1.0], [0.0, 0.0], stroke=(0.1, -0.1), max_velocity=1.0, max_acceleration=1.0
        )
