"""Tests of the neural-network emulator: the thesis's 2-15-1 network and the play-input one."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rigdaq.analysis.epls import ElasticNonlinear
from rigdaq.analysis.metrics import modified_re
from rigdaq.analysis.nn import (
    NeuralSpring,
    frequency_spread,
    grey_box_path,
    moving_average_velocity,
    play_operator,
    train_network,
    train_neural_spring,
)
from rigdaq.errors import SignalError

SPRING = ElasticNonlinear(4e6, 1.5e6, 1.2e6, 0.87)
FS = 25.0  # samples per second: 100 per cycle at 0.25 Hz keeps training small
DT = 1.0 / FS
OUTER = (-0.03, 0.03)
INNER = [(-0.02, 0.01), (-0.04, 0.01), (-0.03, 0.005), (-0.01, 0.008)]
NFEV = 150


def _blocks(spec: list[tuple[float, float]], cycles: int = 2) -> np.ndarray:
    """Signal-1-like blocks of 0.25 Hz sines (offset, amplitude) nesting in the outer loop."""
    t = np.arange(round(cycles * FS / 0.25)) / FS
    return np.concatenate([off + amp * np.sin(2 * np.pi * 0.25 * t) for off, amp in spec])


@pytest.fixture(scope="module")
def data() -> dict[str, np.ndarray]:
    outer = _blocks([OUTER])
    every = _blocks([OUTER, *INNER])
    return {"outer": outer, "all": every, "inner": _blocks(INNER)}


@pytest.fixture(scope="module")
def nets(data: dict[str, np.ndarray]) -> dict[str, NeuralSpring]:
    out = {}
    for name in ("outer", "all"):
        x = data[name]
        out[name] = train_neural_spring(x, SPRING.force(x), dt=DT, max_nfev=NFEV)
    x = data["all"]
    out["play"] = train_neural_spring(x, SPRING.force(x), inputs="play", max_nfev=NFEV)
    return out


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_thesis_network_shape(nets: dict[str, NeuralSpring]) -> None:
    assert nets["all"].network.shape == (2, 15, 1)
    assert nets["play"].network.shape == (4, 15, 1)


def test_outer_loop_network_fits_outer_but_not_inner(
    nets: dict[str, NeuralSpring], data: dict[str, np.ndarray]
) -> None:
    outer, inner = data["outer"], data["inner"]
    on_outer = _rms(nets["outer"].force(outer, DT), SPRING.force(outer))
    on_inner = _rms(nets["outer"].force(inner, DT), SPRING.force(inner))
    assert on_outer < 0.02 * 45_000
    # Kat (2012): trained on the outer loop alone it cannot extrapolate to the inner loops.
    assert on_inner > 3 * on_outer
    all_on_inner = _rms(nets["all"].force(inner, DT), SPRING.force(inner))
    assert all_on_inner < on_inner


def test_all_loops_network_is_good_everywhere(
    nets: dict[str, NeuralSpring], data: dict[str, np.ndarray]
) -> None:
    x = data["all"]
    result = modified_re(SPRING.force(x), nets["all"].force(x, DT), level=10.0)
    assert result.p_level > 80.0  # type: ignore[operator]


def test_grey_box_network_trained_on_epls_data(data: dict[str, np.ndarray]) -> None:
    _, x = grey_box_path(-0.07, 0.01, reversals=25, sample_rate=FS, frequency=0.25, seed=1)
    net = train_neural_spring(x, SPRING.force(x), inputs="play", max_nfev=NFEV)
    test = data["all"]  # never seen in training
    result = modified_re(SPRING.force(test), net.force(test), level=10.0)
    assert result.p_level > 90.0  # type: ignore[operator]


def test_velocity_network_depends_on_frequency(nets: dict[str, NeuralSpring]) -> None:
    freqs = [0.05, 0.25, 1.0, 4.0]
    spread_nn = frequency_spread(nets["all"], 0.03, -0.03, freqs, sample_rate=400.0)
    spread_epls = frequency_spread(SPRING, 0.03, -0.03, freqs, sample_rate=400.0)
    assert spread_nn > 5_000.0  # the same displacement at another frequency: another force
    assert spread_epls < 1e-6  # the spring itself is rate-independent


def test_play_network_is_rate_independent(nets: dict[str, NeuralSpring]) -> None:
    freqs = [0.05, 0.1, 0.5, 1.0, 2.0, 4.0]
    # 400 Hz samples every 1/100 of a cycle and the peaks at every one of these frequencies.
    spread_play = frequency_spread(nets["play"], 0.03, -0.03, freqs, sample_rate=400.0)
    spread_velocity = frequency_spread(nets["all"], 0.03, -0.03, freqs, sample_rate=400.0)
    spread_epls = frequency_spread(SPRING, 0.03, -0.03, freqs, sample_rate=400.0)
    assert spread_epls < 1e-6
    assert spread_play < 1e-6
    assert spread_velocity > 5_000.0
    # Off the exact grid (peaks missed, phases interpolated) it stays small against the
    # velocity network: below 1 % of the 45 kN force amplitude.
    odd = [0.05, 0.13, 0.7, 1.9, 3.3, 4.0]
    assert frequency_spread(nets["play"], 0.03, -0.03, odd, sample_rate=1000.0) < 450.0


def test_play_network_exactly_invariant_to_replay_slower(nets: dict[str, NeuralSpring]) -> None:
    x = np.array([0.0, -0.02, -0.05, -0.03, -0.04, 0.0, -0.06])
    slow = np.concatenate([np.linspace(a, b, 7)[:-1] for a, b in itertools.pairwise(x)])
    slow = np.append(slow, x[-1])
    fast_force = nets["play"].force(x)
    slow_force = nets["play"].force(slow)
    np.testing.assert_allclose(slow_force[::6], fast_force, rtol=1e-12, atol=1e-9)


def test_training_is_seeded(data: dict[str, np.ndarray]) -> None:
    x = data["outer"]
    a = train_neural_spring(x, SPRING.force(x), dt=DT, max_nfev=20, seed=3)
    b = train_neural_spring(x, SPRING.force(x), dt=DT, max_nfev=20, seed=3)
    c = train_neural_spring(x, SPRING.force(x), dt=DT, max_nfev=20, seed=4)
    # Sums in BLAS may round differently run to run, so equal seeds agree to rounding, not bits.
    np.testing.assert_allclose(a.force(x, DT), b.force(x, DT), atol=5.0)
    assert _rms(a.force(x, DT), c.force(x, DT)) > 5.0


def test_network_learns_a_smooth_function() -> None:
    u = np.linspace(-2.0, 3.0, 400)[:, None]
    net = train_network(u, np.sin(u[:, 0]) * 1e4 + 5e3, hidden=8, max_nfev=200)
    np.testing.assert_allclose(net(u), np.sin(u[:, 0]) * 1e4 + 5e3, atol=50.0)


def test_moving_average_velocity() -> None:
    t = np.arange(100) * 0.01
    v = moving_average_velocity(3.0 * t + 1.0, 0.01)
    np.testing.assert_allclose(v[4:], 3.0)
    # The 4-point average of backward differences lags half a window behind.
    v = moving_average_velocity(t**2, 0.01)
    np.testing.assert_allclose(v[4:], 2.0 * (t[4:] - 0.02), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(
    arrays(np.float64, st.integers(1, 40), elements=st.floats(-1.0, 1.0)),
    st.floats(0.0, 0.5),
)
def test_play_operator_properties(x: np.ndarray, width: float) -> None:
    y = play_operator(x, width)
    assert np.all(np.abs(x - y) <= width + 1e-15)
    # Plain-Python reference.
    state, expected = 0.0, []
    for xi in x:
        state = min(max(state, xi - width), xi + width)
        expected.append(state)
    np.testing.assert_array_equal(y, expected)
    # Odd symmetry from the virgin state.
    np.testing.assert_array_equal(play_operator(-x, width), -y)


def test_errors() -> None:
    x = np.linspace(0.0, -0.05, 200)
    with pytest.raises(SignalError, match="inputs must be"):
        train_neural_spring(x, x, inputs="bogus")
    with pytest.raises(SignalError, match="dt"):
        train_neural_spring(x, x)
    with pytest.raises(SignalError, match="cannot train"):
        train_neural_spring(x[:20], x[:20], dt=0.1)
    with pytest.raises(SignalError, match="NaN"):
        play_operator([0.0, float("nan")], 0.1)
    with pytest.raises(SignalError, match="lengths differ"):
        train_neural_spring(x, x[:-1], dt=0.1)
