"""Force signals for calibration (Kat (2012) Appendix A.1, digest section 1)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from rigdaq.errors import SignalError
from rigdaq.signals import default_library, level_history, make_signal, shakedown_sine
from rigdaq.signals.definitions import HistorySignal


def test_shakedown_hits_its_extremes_exactly_every_cycle() -> None:
    t, f = make_signal("shakedown", 100.0)
    assert f.min() == pytest.approx(-44_600.0, abs=1e-8)
    assert f.max() == 0.0
    troughs = f[100::200]  # t = 1, 3, 5, ... s at 0.5 Hz
    assert troughs.size == 70
    np.testing.assert_allclose(troughs, -44_600.0, rtol=0, atol=1e-8)
    assert t[-1] == 140.0


def test_shakedown_is_the_thesis_sine() -> None:
    t, f = make_signal("shakedown", 100.0)
    np.testing.assert_allclose(f, -22_300.0 + 22_300.0 * np.cos(np.pi * t), rtol=0, atol=1e-8)
    np.testing.assert_allclose(f[:-1].mean(), -22_300.0, rtol=1e-9)


def test_shakedown_cycle_count_is_a_parameter(assert_at_rest: Callable[..., None]) -> None:
    t, f = shakedown_sine(50.0, cycles=3)
    assert t[-1] == 6.0
    assert_at_rest(t, f)


@pytest.mark.parametrize("name", ["shakedown", "calibration"])
def test_force_signals_start_and_end_at_rest(
    name: str, assert_at_rest: Callable[..., None]
) -> None:
    assert_at_rest(*make_signal(name, 100.0))


@pytest.mark.parametrize("rate", [100.0, 37.0])
def test_calibration_hits_its_extremes_exactly(rate: float) -> None:
    _, f = make_signal("calibration", rate)
    assert f.min() == -39_639.0
    assert f.max() == 19_819.6


def test_calibration_has_reversals_and_dwells() -> None:
    definition = default_library().get("calibration")
    assert isinstance(definition, HistorySignal)
    levels = [0.0] + [level for level, _ in definition.levels]
    steps = np.sign(np.diff(levels))
    steps = steps[steps != 0]
    reversals = int(np.count_nonzero(np.diff(steps)))
    assert reversals >= 4
    assert all(dwell > 0 for _, dwell in definition.levels)
    _, f = make_signal("calibration", 100.0)
    at_peak = np.count_nonzero(f == -39_639.0) / 100.0
    assert at_peak == pytest.approx(15.0, abs=0.05)


def test_levels_are_visited_loading_and_unloading() -> None:
    definition = default_library().get("calibration")
    assert isinstance(definition, HistorySignal)
    levels = [0.0] + [level for level, _ in definition.levels]
    for level in (-9909.75, -19819.5, -29729.25, 9909.8):
        approaches = {
            np.sign(levels[i] - levels[i - 1]) for i in range(1, len(levels)) if levels[i] == level
        }
        assert approaches == {-1.0, 1.0}, level


def test_ramp_rate_is_pi_over_two_times_the_mean() -> None:
    t, f = level_history([(-4000.0, 1.0), (0.0, 0.0)], 2000.0, 1000.0)
    assert t[-1] == 5.0
    assert np.abs(np.gradient(f, t)).max() == pytest.approx(np.pi / 2 * 2000.0, rel=1e-4)


def test_a_history_that_does_not_end_at_zero_is_refused() -> None:
    with pytest.raises(SignalError, match="end"):
        level_history([(-4000.0, 1.0)], 2000.0, 100.0)
