"""Turning points, branches and loops of force-displacement records."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.analysis.loops import branches, loops, split_record, turning_points
from rigdaq.errors import SignalError


def _nested(rng: np.random.Generator | None = None) -> np.ndarray:
    """An outer cycle -30..0 mm, then two inner cycles, 100 samples per second at 0.25 Hz."""
    t = np.arange(400) / 100.0
    outer = -0.015 + 0.015 * np.cos(2 * np.pi * 0.25 * t)
    inner = -0.02 + 0.005 * np.cos(2 * np.pi * 0.25 * t)
    x = np.concatenate([outer, np.linspace(0.0, -0.015, 50), inner, inner])
    if rng is not None:
        x = x + rng.normal(0, 2e-5, x.size)
    return x


def test_turning_points_of_a_triangle_wave() -> None:
    x = np.interp(np.arange(41), [0, 10, 20, 30, 40], [0.0, -1.0, 0.5, -0.5, 0.0])
    assert turning_points(x, 0.1).tolist() == [0, 10, 20, 30, 40]


def test_noise_below_threshold_adds_no_turning_point() -> None:
    clean = turning_points(_nested(), 1e-3)
    noisy = turning_points(_nested(np.random.default_rng(0)), 1e-3)
    assert noisy.size == clean.size
    assert np.all(np.abs(noisy - clean) <= 12)  # noise moves an extreme only on its flat top


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=2, max_size=60))
def test_turning_points_alternate_and_exceed_threshold(values: list[float]) -> None:
    x = np.asarray(values)
    tps = turning_points(x, 0.1)
    assert tps[0] == 0
    assert tps[-1] == x.size - 1
    assert np.all(np.diff(tps) > 0)
    steps = np.diff(x[tps])[:-1]  # the last move may be an unfinished one
    assert np.all(np.abs(steps) > 0.1)
    assert np.all(np.sign(steps[1:]) == -np.sign(steps[:-1]))


def test_loading_away_from_zero_unloading_towards_it() -> None:
    x = np.interp(np.arange(41), [0, 10, 20, 30, 40], [-0.01, -0.03, -0.005, -0.02, 0.01])
    got = [(b.direction, b.kind) for b in branches(x, 1e-3)]
    assert got == [(-1, "loading"), (1, "unloading"), (-1, "loading"), (1, "mixed")]
    x = np.interp(np.arange(31), [0, 10, 20, 30], [0.005, 0.02, 0.004, 0.03])
    got = [(b.direction, b.kind) for b in branches(x, 1e-3)]
    assert got == [(1, "loading"), (-1, "unloading"), (1, "loading")]


def test_outer_and_inner_loops() -> None:
    rec = split_record(_nested(np.random.default_rng(1)))
    assert rec.outer is not None
    assert rec.outer.span == pytest.approx(0.03, rel=0.01)
    assert len(rec.inner) >= 1
    for lp in rec.inner:
        assert rec.outer.x_min - 1e-4 <= lp.x_min and lp.x_max <= rec.outer.x_max + 1e-4
        assert lp.span < rec.outer.span
    assert all(lp.start < lp.turn < lp.stop for lp in loops(_nested(), 1e-3))


def test_bad_input_refused() -> None:
    with pytest.raises(SignalError):
        turning_points([0.0, np.nan, 1.0], 0.1)
    with pytest.raises(SignalError):
        turning_points([0.0], 0.1)
