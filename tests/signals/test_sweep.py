"""The constant-amplitude 0.05-4 Hz sweep and the sines (digest section 0 and 3)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from rigdaq.errors import SignalError
from rigdaq.signals import default_library, make_signal, sine_sweep, sweep_frequency, sweep_phase
from rigdaq.signals.definitions import SweepSignal


@pytest.mark.parametrize("method", ["logarithmic", "linear"])
def test_phase_derivative_is_the_instantaneous_frequency(method: str) -> None:
    tau = np.linspace(-5.0, 105.0, 110001)
    phase = sweep_phase(tau, 0.05, 4.0, 100.0, method)  # type: ignore[arg-type]
    numeric = np.gradient(phase, tau) / (2.0 * np.pi)
    exact = sweep_frequency(tau, 0.05, 4.0, 100.0, method)  # type: ignore[arg-type]
    np.testing.assert_allclose(numeric[1:-1], exact[1:-1], rtol=0, atol=2e-4)
    assert exact[0] == 0.05 and exact[-1] == 4.0
    assert phase[tau.searchsorted(0.0)] == pytest.approx(0.0, abs=1e-3)


def test_logarithmic_sweep_doubles_frequency_in_equal_times() -> None:
    f = sweep_frequency([0.0, 25.0, 50.0, 75.0, 100.0], 0.25, 4.0, 100.0)
    np.testing.assert_allclose(f, [0.25, 0.5, 1.0, 2.0, 4.0], rtol=1e-12)


def test_library_sweep_runs_from_0_05_to_4_hz_by_zero_crossings() -> None:
    definition = default_library().get("sweep")
    assert isinstance(definition, SweepSignal)
    assert (definition.f0, definition.f1) == (0.05, 4.0)
    t, x = make_signal("sweep", 200.0)
    core = (t >= definition.taper) & (t <= definition.taper + definition.duration)
    centred = x[core] - definition.offset
    upward = np.flatnonzero((centred[:-1] < 0.0) & (centred[1:] >= 0.0))
    crossing_t = t[core][upward]
    measured = 1.0 / np.diff(crossing_t)
    expected = sweep_frequency(
        crossing_t[:-1] + np.diff(crossing_t) / 2 - definition.taper, 0.05, 4.0, 300.0
    )
    np.testing.assert_allclose(measured, expected, rtol=2e-2)
    assert measured[0] < 0.08  # the first whole cycle, centred about 10 s into the sweep
    assert measured[-1] == pytest.approx(4.0, rel=0.01)


def test_sweep_amplitude_is_constant_between_the_tapers() -> None:
    t, x = sine_sweep(
        100.0, f0=0.5, f1=2.0, duration=40.0, offset=-0.02, amplitude=0.005, taper=4.0
    )
    core = (t >= 4.0) & (t <= 44.0)
    assert x[core].max() == pytest.approx(-0.015, abs=2e-5)
    assert x[core].min() == pytest.approx(-0.025, abs=2e-5)


@pytest.mark.parametrize("name", ["sweep", "sine-0.05", "sine-0.5"])
def test_sines_and_sweep_start_and_end_at_rest(
    name: str, assert_at_rest: Callable[..., None]
) -> None:
    assert_at_rest(*make_signal(name, 200.0))


@pytest.mark.parametrize(("name", "frequency"), [("sine-0.05", 0.05), ("sine-0.5", 0.5)])
def test_sines_peak_at_their_frequency(
    name: str, frequency: float, spectral_peak: Callable[..., float]
) -> None:
    t, x = make_signal(name, 50.0)
    assert spectral_peak(t, x) == pytest.approx(frequency, abs=1.5 / t[-1])
    assert x.min() == pytest.approx(-0.033, abs=1e-9)


def test_sweep_needs_a_rate_above_twice_its_top_frequency() -> None:
    with pytest.raises(SignalError, match="too low"):
        make_signal("sweep", 8.0)
