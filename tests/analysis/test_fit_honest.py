"""Honest fits: status, named warnings and never a zero sigma (rigdaq.analysis.fit_status).

The data come from models the EPLS is not (a Bouc-Wen spring, a stick-slip blade stack of
rigdaq.sim.springs), from a purely elastic spring, a drifting one and a noisy one.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.analysis.epls import MODELS, ElasticNonlinear
from rigdaq.analysis.fit import FitResult, fit_epls
from rigdaq.analysis.fit_status import (
    LOOP_PARAMETERS,
    OWNER,
    UNDETERMINED_FRACTION,
    fy_plateau,
    sigmas,
    undetermined_reasons,
)
from rigdaq.sim.springs import BoucWenSpring, StickSlipSpring

from .test_fit import MULTI_LEAF, signal1_like


def _noise(x: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, sigma, x.size)


def _no_zero_sigma(fit: FitResult) -> None:
    for sd in (*fit.uncertainty.values(), *fit.bootstrap.values()):
        assert np.isnan(sd) or sd > 1e-9


def test_right_model_has_a_clean_status() -> None:
    x = signal1_like()
    fit = fit_epls(x, MULTI_LEAF.force(x) + _noise(x, 50.0, 1), bootstrap=10)
    assert fit.warnings == ()
    s = fit.status
    assert s.converged and s.iterations > 0 and s.cost > 0 and s.pinned == () and s.starts >= 1
    assert s.noise == pytest.approx(50.0, rel=0.1)
    assert s.cost == pytest.approx(0.5 * fit.rms**2 * fit.n_samples, rel=1e-9)
    assert set(s.halves) == set(fit.params)
    _no_zero_sigma(fit)


@pytest.mark.parametrize(
    "spring",
    [BoucWenSpring(4.5e6, 0.32, 365.0, 365.0), StickSlipSpring(1.31e6, 4.5e6, 7, 0.1, 400.0)],
    ids=["bouc-wen", "stick-slip"],
)
def test_another_hysteresis_model_warns_model_error(spring: object) -> None:
    x = signal1_like()
    fit = fit_epls(x, spring.force(x) + _noise(x, 50.0, 2), bootstrap=10)  # type: ignore[attr-defined]
    assert "model-error" in fit.causes
    assert fit.rms > 3.0 * fit.status.noise
    _no_zero_sigma(fit)


def test_elastic_data_pins_kl_and_leaves_k_and_fy_undetermined() -> None:
    """The issue's case: fy got 0.0 (Jacobian) and 9e-16 (bootstrap) on elastic data."""
    x = signal1_like()
    fit = fit_epls(x, 1.4e6 * x + _noise(x, 50.0, 3), bootstrap=10)
    assert {"pinned", "undetermined"} <= set(fit.causes)
    assert "kL = kUL" in fit.status.pinned
    assert set(fit.status.undetermined) == {"k", "fy"}
    assert np.isinf(fit.uncertainty["k"]) and np.isinf(fit.uncertainty["fy"])
    assert np.isinf(fit.bootstrap["fy"])
    assert np.isnan(fit.uncertainty["kL"])  # set by the pinned kL - kUL
    assert 0.0 < fit.uncertainty["kUL"] < 100.0  # the one line the data do determine
    assert fit.params["kUL"] == pytest.approx(1.4e6, rel=1e-3)
    _no_zero_sigma(fit)


def test_drifting_spring_warns_drift() -> None:
    """Stiffness 5 % up over the record: the halves' fits are many sigmas apart."""
    x = signal1_like()
    f = MULTI_LEAF.force(x) * np.linspace(1.0, 1.05, x.size) + _noise(x, 50.0, 4)
    fit = fit_epls(x, f)
    assert "drift" in fit.causes
    (first, s1, second, s2) = fit.status.halves["kL"]
    assert second > first and abs(second - first) > 5 * np.hypot(s1, s2)
    _no_zero_sigma(fit)


def test_high_noise_fit_leaves_the_fy_plateau_and_stays_honest() -> None:
    """500 N noise: no warning, fy above its plateau, every parameter within 4 sigma."""
    x = signal1_like()
    fit = fit_epls(x, MULTI_LEAF.force(x) + _noise(x, 500.0, 5))
    p = fit.params
    assert p["fy"] > fy_plateau(p["k"], p["kL"], p["kUL"])
    assert fit.warnings == ()
    for key, value in p.items():
        assert abs(value - getattr(MULTI_LEAF, key)) < 4.0 * fit.uncertainty[key], key


def test_start_in_the_plateau_is_profiled_out() -> None:
    """A spring whose truth fy is well above fy*: a start at fy* would never move."""
    truth = ElasticNonlinear(4.5e6, 1.55e6, 1.2e6, 0.95)
    x = signal1_like()
    fit = fit_epls(x, truth.force(x) + _noise(x, 50.0, 6))
    assert fit.params["fy"] == pytest.approx(0.95, abs=0.01)
    assert fit.warnings == ()


def test_plateau_closed_form() -> None:
    """fy* is the force fraction where the solid line from a loading-line turning point meets
    the unloading line (Table 3.1 corner): below it the elastic-nonlinear model is
    elastic-linear, above it it is not."""
    k, kL, kUL = 4.5e6, 1.55e6, 1.2e6
    star = fy_plateau(k, kL, kUL)
    x = np.concatenate([np.linspace(0.0, -0.03, 301), np.linspace(-0.03, -0.005, 251)])
    below = [ElasticNonlinear(k, kL, kUL, fy).force(x) for fy in (0.3, star - 1e-6)]
    np.testing.assert_allclose(below[0], below[1], atol=1e-6)
    above = ElasticNonlinear(k, kL, kUL, min(star + 0.05, 1.0)).force(x)
    assert np.max(np.abs(above - below[0])) > 100.0
    assert fy_plateau(k, kL, kL) == pytest.approx(1.0)


@given(st.integers(0, 2**32 - 1))
def test_sigmas_are_the_ols_standard_errors_of_a_linear_model(seed: int) -> None:
    """For a linear model the Jacobian sigma is the closed form s^2 (J^T J)^-1; a zero column
    is undetermined (inf), a variable held at its bound gives nan to the parameter it owns."""
    rng = np.random.default_rng(seed)
    jac = rng.normal(size=(200, 4)) * np.array([1.0, 1e3, 1e-3, 10.0])
    r = rng.normal(size=200)
    sd, und = sigmas(jac, r, np.eye(4), np.zeros(4, bool))
    expected = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)) * (r @ r) / (200 - 4))
    np.testing.assert_allclose(sd, expected, rtol=1e-9)
    assert not und.any()
    jac[:, 1] = 0.0
    sd, und = sigmas(jac, r, np.eye(4), np.zeros(4, bool))
    assert und.tolist() == [False, True, False, False] and np.isinf(sd[1])
    assert np.isfinite(sd[[0, 2, 3]]).all()
    sd, _ = sigmas(jac, r, np.eye(4), np.array([False, True, False, False]))
    assert np.isnan(sd[OWNER[1]]) and np.isfinite(sd[[0, 2, 3]]).all()


FORMULATIONS = ("elastic-linear", "smooth", "elastic-nonlinear")


def _loop_parameters(model: str) -> set[str]:
    return {"k", "fy"} if model == "elastic-nonlinear" else {"k"}


@pytest.mark.parametrize("noise_seed", [None, 0, 1, 2, 15], ids=lambda s: f"seed{s}")
@pytest.mark.parametrize("model", FORMULATIONS)
def test_elastic_data_leave_the_loop_parameters_undetermined(
    model: str, noise_seed: int | None
) -> None:
    """F = k x, exact or with 50 N noise: every formulation flags k (and fy) undetermined.
    The issue's case: with noise the fit finds a spurious loop of tens of N/m, k got a finite
    sigma (2 % to 13000 %) and, in elastic-linear and smooth, no warning at all."""
    x = signal1_like()
    f = 1.4e6 * x + (0.0 if noise_seed is None else _noise(x, 50.0, noise_seed))
    fit = fit_epls(x, f, model=model, bootstrap=10)  # type: ignore[arg-type]
    assert set(fit.status.undetermined) == _loop_parameters(model)
    assert "undetermined" in fit.causes
    text = next(w.message for w in fit.warnings if w.cause == "undetermined")
    assert text.startswith("the data do not determine k (") and text.endswith(
        "do not quote it" if model != "elastic-nonlinear" else "do not quote them"
    )
    assert fit.params["kUL"] == pytest.approx(1.4e6, rel=1e-3)  # the line itself is measured
    _no_zero_sigma(fit)


@pytest.mark.parametrize("model", FORMULATIONS)
def test_identifiable_spring_flags_nothing(model: str) -> None:
    """Data of the formulation itself, every parameter identifiable: none undetermined."""
    keys = ("k", "kL", "kUL", "fy") if model == "elastic-nonlinear" else ("k", "kL", "kUL")
    truth = MODELS[model](**{k: getattr(MULTI_LEAF, k) for k in keys})
    x = signal1_like()
    fit = fit_epls(x, truth.force(x) + _noise(x, 50.0, 8), model=model, bootstrap=10)  # type: ignore[arg-type]
    assert fit.status.undetermined == () and fit.warnings == ()


@settings(max_examples=12)
@given(
    model=st.sampled_from(FORMULATIONS),
    kL=st.floats(0.8e6, 2.0e6),
    unloading=st.floats(0.7, 0.9),
    solid=st.floats(2.0, 4.0),
    above=st.floats(0.05, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_identifiable_parameter_sets_flag_nothing(
    model: str, kL: float, unloading: float, solid: float, above: float, seed: int
) -> None:
    """Over EPLS parameter sets with a loop well above the noise (kUL 70-90 % of kL, k 2-4 x
    kL, fy above its plateau): no parameter flagged, each sigma well under the fraction."""
    k, kUL = solid * kL, unloading * kL
    params = {"k": k, "kL": kL, "kUL": kUL}
    if model == "elastic-nonlinear":
        star = fy_plateau(k, kL, kUL)
        params["fy"] = min(star + 0.05 + above * (0.99 - star - 0.05), 0.99)
    x = signal1_like()
    f = MODELS[model](**params).force(x) + _noise(x, 50.0, seed)
    fit = fit_epls(x, f, model=model, halves=False)  # type: ignore[arg-type]
    assert fit.status.undetermined == (), fit.warnings
    for key, sd in fit.uncertainty.items():
        assert sd < 0.1 * UNDETERMINED_FRACTION * fit.params[key], key


@settings(max_examples=12)
@given(
    model=st.sampled_from(FORMULATIONS),
    stiffness=st.floats(0.3e6, 5.0e6),
    scale=st.floats(0.3, 1.5),
)
def test_elastic_parameter_sets_flag_the_loop_parameters(
    model: str, stiffness: float, scale: float
) -> None:
    """F = k x for any stiffness and amplitude: k (and fy) undetermined in every formulation."""
    x = scale * signal1_like()
    fit = fit_epls(x, stiffness * x, model=model, halves=False)  # type: ignore[arg-type]
    assert set(fit.status.undetermined) == _loop_parameters(model)


def test_undetermined_reasons_apply_the_fraction_to_either_sigma() -> None:
    """Above the fraction of the value (Jacobian or bootstrap) is undetermined, below is not;
    nan (pinned) says nothing; a loop within 2 sigma of 0, or held at kL = kUL, takes the loop
    parameters along."""
    p = {"k": 4.0e6, "kL": 1.5e6, "kUL": 1.2e6, "fy": 0.8}
    f = UNDETERMINED_FRACTION
    jac = {"k": 0.99 * f * 4.0e6, "kL": 1.01 * f * 1.5e6, "kUL": float("nan"), "fy": 0.01}
    boot = {"k": 0.5 * f * 4.0e6, "kL": 10.0, "kUL": 10.0, "fy": 1.01 * f * 0.8}
    wide = (3.0e5, 100.0)
    assert undetermined_reasons(p, [jac, {}], wide) == {"kL": "sigma 50.5 % of its value"}
    assert set(undetermined_reasons(p, [jac, boot], wide)) == {"kL", "fy"}
    assert set(undetermined_reasons(p, [{"k": float("inf")}], wide)) == {"k"}
    loopless = undetermined_reasons(p, [{}], (100.0, 1.01 * f * 100.0))
    assert set(loopless) == set(LOOP_PARAMETERS) and "no loop" in loopless["k"]
    assert undetermined_reasons(p, [{}], (100.0, 0.99 * f * 100.0)) == {}
    pinned = undetermined_reasons(p, [{}], (0.0, float("nan")))  # kL = kUL held: no loop
    assert pinned == {"k": "no loop: kL = kUL", "fy": "no loop: kL = kUL"}
