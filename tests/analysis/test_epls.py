"""Closed forms and properties of the three EPLS formulations (Kat (2012) Ch 3 section 2)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.analysis.epls import (
    ElasticLinear,
    ElasticNonlinear,
    SmoothEPLS,
    layered_bounds,
)
from rigdaq.errors import ConfigError, SignalError

K, KL, KUL, FY = 4.5e6, 1.55e6, 1.2e6, 0.87

MODELS = [
    ElasticLinear(K, KL, KUL),
    ElasticNonlinear(K, KL, KUL, FY),
    SmoothEPLS(K, KL, KUL),
    SmoothEPLS(K, KL, KUL, 2.0),
    SmoothEPLS(K, KL, KUL, 1.5),
]
IDS = ["linear", "nonlinear", "smooth", "smooth-n2", "smooth-n1.5"]

vertices = st.lists(
    st.floats(min_value=-0.04, max_value=0.02, allow_nan=False), min_size=2, max_size=12
)


def _path(vx: list[float], counts: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-linear path through the vertices, counts[i] samples per segment (> 0)."""
    pieces = [np.array([vx[0]])]
    where = [0]
    for a, b, n in zip(vx[:-1], vx[1:], counts, strict=False):
        t = np.arange(1, n + 1) / n
        seg = np.clip(a + t * (b - a), min(a, b), max(a, b))
        seg[-1] = b
        pieces.append(seg)
        where.append(where[-1] + n)
    return np.concatenate(pieces), np.array(where)


def test_virgin_state_reaches_first_sample_on_loading_line() -> None:
    for model in MODELS:
        assert model.force([-0.02])[0] == pytest.approx(KL * -0.02)
        assert model.force([0.01])[0] == pytest.approx(KL * 0.01)


def test_elastic_linear_closed_form_corner() -> None:
    x0 = -0.03
    x = np.array([x0, -0.029, -0.025, -0.02])
    f = ElasticLinear(K, KL, KUL).force(x)
    xc = (K * x0 - KL * x0) / (K - KUL)  # solid line meets F = kUL x
    expected = np.where(x < xc, KL * x0 + K * (x - x0), KUL * x)
    np.testing.assert_allclose(f, expected, rtol=1e-12)


def test_elastic_nonlinear_fillet_closed_form() -> None:
    x0 = -0.032
    f0 = KL * x0
    fyl = FY * f0  # Eq 3.4, unloading branch
    xy = x0 + (fyl - f0) / K
    ue = 2 * (fyl - KUL * xy) / (KUL - K)
    x = np.concatenate([[x0], np.linspace(x0, -0.005, 400)[1:]])
    f = ElasticNonlinear(K, KL, KUL, FY).force(x)
    u = x - xy
    fillet = fyl + K * u + (KUL - K) * u**2 / (2 * ue)
    expected = np.where(u <= 0, f0 + K * (x - x0), np.where(u < ue, fillet, KUL * x))
    np.testing.assert_allclose(f, expected, rtol=1e-12, atol=1e-9)
    # tangent to the layered line where the fillet ends: F - kUL x = (Fy - kUL xy)(1 - u/ue)^2
    inside = (u > 0) & (u < ue)
    np.testing.assert_allclose(
        f[inside] - KUL * x[inside], (fyl - KUL * xy) * (1 - u[inside] / ue) ** 2, atol=1e-7
    )


def test_table_3_2_yield_fraction_is_eq_3_4() -> None:
    # loop 1 of Table 3.2: TP = -4.983e4 N, Fy = -4.332e4 N -> fy = 0.869
    assert pytest.approx(0.869, abs=5e-4) == -4.332e4 / -4.983e4
    model = ElasticNonlinear(K, KL, KUL, 0.869)
    x_tp = -4.983e4 / KL
    x = np.linspace(x_tp, 0.0, 20001)
    f = model.force(x)
    solid = -4.983e4 + K * (x - x_tp)
    deviates = np.flatnonzero(np.abs(f - solid) > 1e-6)[0]
    assert f[deviates - 1] == pytest.approx(-4.332e4, rel=2e-3)


def test_elastic_nonlinear_is_elastic_linear_when_corner_comes_first() -> None:
    # fy = 0.1 puts Fy beyond the corner on every branch
    x = -0.02 + 0.01 * np.sin(np.linspace(0, 20, 3000))
    lin = ElasticLinear(K, KL, KUL).force(x)
    non = ElasticNonlinear(K, KL, KUL, 0.1).force(x)
    np.testing.assert_array_equal(non, lin)


def test_smooth_tends_to_elastic_linear_when_sharp() -> None:
    x = -0.02 + 0.012 * np.sin(np.linspace(0, 20, 3000))
    lin = ElasticLinear(K, KL, KUL).force(x)
    sharp = SmoothEPLS(K, KL, KUL, 60.0).force(x)
    assert np.max(np.abs(sharp - lin)) < 0.02 * np.max(np.abs(lin))


def test_three_formulations_on_one_history() -> None:
    """All three share the layered lines and differ only in the transition."""
    t = np.linspace(0, 16, 1601)
    x = -0.016 + 0.016 * np.sin(2 * np.pi * 0.25 * t)
    forces = {name: m.force(x) for name, m in zip(IDS, MODELS, strict=True)}
    lin, non, smooth = forces["linear"], forces["nonlinear"], forces["smooth"]
    # the solid line is followed longest by elastic-linear, so its loop is the widest
    area = {n: abs(np.trapezoid(f[400:], x[400:])) for n, f in forces.items()}
    assert area["linear"] > area["nonlinear"] > 0
    assert area["linear"] > area["smooth"] > 0
    # loading from the origin (each TP_L is at x = 0, F = 0) both follow F = kL x exactly
    loading = np.r_[True, np.diff(x) < 0]
    np.testing.assert_allclose(non[loading], KL * x[loading], rtol=1e-12)
    np.testing.assert_allclose(lin[loading], KL * x[loading], rtol=1e-12)
    assert np.max(np.abs(smooth - lin)) < 0.1 * np.max(np.abs(lin))


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_stepper_equals_whole_history(model: ElasticLinear) -> None:
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(0, 0.002, 500)) * 0.2 - 0.01
    whole = model.force(x)
    stepper = model.stepper()
    stepped = np.array([stepper.step(v) for v in x])
    np.testing.assert_array_equal(stepped, whole)
    chunked = model.stepper()
    parts = np.concatenate([chunked.advance(c) for c in np.array_split(x, 7)])
    np.testing.assert_array_equal(parts, whole)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@settings(max_examples=60, deadline=None)
@given(vx=vertices, counts=st.lists(st.integers(1, 6), min_size=11, max_size=11))
def test_force_between_layered_lines(
    model: ElasticLinear, vx: list[float], counts: list[int]
) -> None:
    x, _ = _path(vx, counts)
    f = model.force(x)
    lo, hi = layered_bounds(x, model.kL, model.kUL)
    tol = 1e-9 * (1 + np.abs(f))
    assert np.all(f >= lo - tol)
    assert np.all(f <= hi + tol)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@settings(max_examples=60, deadline=None)
@given(vx=vertices, counts=st.lists(st.integers(1, 6), min_size=11, max_size=11))
def test_odd_symmetric(model: ElasticLinear, vx: list[float], counts: list[int]) -> None:
    x, _ = _path(vx, counts)
    np.testing.assert_allclose(model.force(-x), -model.force(x), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@settings(max_examples=60, deadline=None)
@given(
    vx=vertices,
    coarse=st.lists(st.integers(1, 4), min_size=11, max_size=11),
    factor=st.integers(2, 9),
)
def test_rate_independent(
    model: ElasticLinear, vx: list[float], coarse: list[int], factor: int
) -> None:
    """More samples on each straight segment (a slower replay) leave the vertex forces alone."""
    x1, at1 = _path(vx, coarse)
    x2, at2 = _path(vx, [c * factor for c in coarse])
    np.testing.assert_array_equal(model.force(x2)[at2], model.force(x1)[at1])


@pytest.mark.parametrize("model", MODELS[:2], ids=IDS[:2])
@settings(max_examples=60, deadline=None)
@given(
    x_tp=st.floats(-0.04, -0.005),
    frac=st.floats(0.05, 0.95),
    cycles=st.integers(1, 4),
)
def test_small_cycles_stay_on_slope_k(
    model: ElasticLinear, x_tp: float, frac: float, cycles: int
) -> None:
    """Cycles inside the solid-beam range after a turning point on the loading line."""
    f_tp = KL * x_tp
    corner = abs(x_tp) * (1 - (K - KL) / (K - KUL))  # elastic-linear range
    elastic = min(corner, (1 - FY) * abs(f_tp) / K)  # and the unloading yield (Eq 3.4)
    amp = frac * elastic
    x = np.concatenate([[x_tp], np.tile([x_tp + amp, x_tp], cycles)])
    f = model.force(x)
    np.testing.assert_allclose(f, f_tp + K * (x - x_tp), rtol=1e-12, atol=1e-6)


def test_invalid_parameters_refused() -> None:
    with pytest.raises(ConfigError):
        ElasticLinear(1e6, 1.5e6, 1.2e6)
    with pytest.raises(ConfigError):
        ElasticLinear(4e6, 1.2e6, 1.5e6)
    with pytest.raises(ConfigError):
        ElasticNonlinear(4e6, 1.5e6, 1.2e6, 1.2)
    with pytest.raises(ConfigError):
        SmoothEPLS(4e6, 1.5e6, -1.0)


def test_non_finite_history_refused() -> None:
    with pytest.raises(SignalError):
        ElasticLinear(K, KL, KUL).force([0.0, np.nan])
    with pytest.raises(SignalError):
        ElasticLinear(K, KL, KUL).force(np.zeros((2, 2)))
    with pytest.raises(SignalError):
        ElasticLinear(K, KL, KUL).stepper().step(np.inf)
