"""Shared checks of the signal tests, as fixtures (the importlib import mode allows no helpers)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray


def _assert_at_rest(t: NDArray[np.float64], y: NDArray[np.float64]) -> None:
    """Zero at both ends, and the end steps are second order: |y1 - y0| <= a_max dt^2.

    A start with velocity v0 makes the first step about v0 dt; a start at rest makes it about
    a0 dt^2 / 2, so the bound tells the two apart at any usable sample rate.
    """
    dt = t[1] - t[0]
    a_max = np.abs(np.diff(y, 2)).max() / dt**2
    assert y[0] == 0.0
    assert y[-1] == 0.0
    assert abs(y[1] - y[0]) <= a_max * dt**2
    assert abs(y[-1] - y[-2]) <= a_max * dt**2


def _spectral_peak(t: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """Frequency [Hz] of the largest bin of the spectrum of y about its mean."""
    spectrum = np.abs(np.fft.rfft(y - y.mean()))
    return float(np.fft.rfftfreq(y.size, t[1] - t[0])[np.argmax(spectrum)])


def _power_fraction_above(t: NDArray[np.float64], y: NDArray[np.float64], f: float) -> float:
    """Share of the power of y about its mean at frequencies above f."""
    power = np.abs(np.fft.rfft(y - y.mean())) ** 2
    freqs = np.fft.rfftfreq(y.size, t[1] - t[0])
    return float(power[freqs > f].sum() / power.sum())


@pytest.fixture
def assert_at_rest() -> Callable[[NDArray[np.float64], NDArray[np.float64]], None]:
    return _assert_at_rest


@pytest.fixture
def spectral_peak() -> Callable[[NDArray[np.float64], NDArray[np.float64]], float]:
    return _spectral_peak


@pytest.fixture
def power_fraction_above() -> Callable[[NDArray[np.float64], NDArray[np.float64], float], float]:
    return _power_fraction_above
