"""Parameter recovery of fit_epls on simulated records (Kat (2012) Ch 3 section 2)."""

import numpy as np
import pytest

from rigdaq.analysis.epls import ElasticLinear, ElasticNonlinear, SmoothEPLS
from rigdaq.analysis.fit import fit_epls
from rigdaq.analysis.loaded_length import predict_layout
from rigdaq.errors import SignalError

# multi-leaf-like: kL = 1.55 kN/mm reaches -50 kN near -32 mm; fy as Table 3.2
MULTI_LEAF = ElasticNonlinear(k=4.5e6, kL=1.55e6, kUL=1.2e6, fy=0.87)
PARABOLIC = ElasticLinear(k=6.0e6, kL=0.95e6, kUL=0.85e6)  # small loop, rapid transition


def signal1_like(rate: float = 100.0, cycles: int = 3) -> np.ndarray:
    """Nested 0.25 Hz sinusoid blocks (offset, amplitude) reaching slightly into extension."""
    blocks = [(-0.015, 0.017), (-0.020, 0.010), (-0.010, 0.008), (-0.025, 0.006), (-0.015, 0.005)]
    period = 4.0
    parts, prev = [], 0.0
    for off, amp in blocks:
        t = np.arange(round(period * rate)) / rate
        parts.append(prev + (off - prev) * 0.5 * (1 - np.cos(np.pi * t / period)))
        t = np.arange(round(cycles * period * rate)) / rate
        parts.append(off + amp * np.sin(2 * np.pi * t / period))
        prev = off
    return np.concatenate(parts)


def _noisy(model: ElasticLinear | ElasticNonlinear | SmoothEPLS, seed: int) -> tuple:
    x = signal1_like()
    rng = np.random.default_rng(seed)
    return x, model.force(x) + rng.normal(0.0, 50.0, x.size)


def _within(params: dict, model: object, rel: float) -> None:
    for key, value in params.items():
        assert value == pytest.approx(getattr(model, key), rel=rel), key


def test_signal1_like_history_matches_the_digest() -> None:
    x = signal1_like()
    assert x.min() == pytest.approx(-0.032)
    assert 0.0 < x.max() < 0.005  # slightly into extension
    assert MULTI_LEAF.force(x).min() == pytest.approx(-49.6e3, rel=0.01)


def test_elastic_nonlinear_recovered_within_2_percent() -> None:
    x, f = _noisy(MULTI_LEAF, 1)
    fit = fit_epls(x, f)
    _within(fit.params, MULTI_LEAF, 0.02)
    assert fit.rms == pytest.approx(50.0, rel=0.1)  # down to the noise
    for key, sd in fit.uncertainty.items():
        assert abs(fit.params[key] - getattr(MULTI_LEAF, key)) < 5 * sd + 1e-3 * fit.params[key]
    assert fit.initial["fy"] < 1.0
    np.testing.assert_allclose(fit.build().force(x), f, atol=6 * 50.0)
    assert predict_layout(fit, "Normal", "Normal").params == pytest.approx(fit.params)


def test_parabolic_elastic_linear_recovered_within_2_percent() -> None:
    x, f = _noisy(PARABOLIC, 2)
    fit = fit_epls(x, f, model="elastic-linear")
    _within(fit.params, PARABOLIC, 0.02)
    assert set(fit.params) == {"k", "kL", "kUL"}


def test_smooth_recovered_within_2_percent() -> None:
    truth = SmoothEPLS(4.5e6, 1.55e6, 1.2e6)
    x, f = _noisy(truth, 3)
    _within(fit_epls(x, f, model="smooth").params, truth, 0.02)


def test_three_formulations_fitted_to_one_record() -> None:
    """On elastic-nonlinear data its own formulation fits to the noise, the others do not."""
    x, f = _noisy(MULTI_LEAF, 4)
    fits = {m: fit_epls(x, f, model=m) for m in ("elastic-nonlinear", "elastic-linear", "smooth")}
    assert fits["elastic-nonlinear"].rms < 60.0
    assert fits["elastic-linear"].rms > 1.5 * fits["elastic-nonlinear"].rms
    assert fits["smooth"].rms > fits["elastic-nonlinear"].rms
    for fit in fits.values():  # the layered lines are common to all three
        assert fit.params["kL"] == pytest.approx(MULTI_LEAF.kL, rel=0.02)


def test_metrics_reported() -> None:
    x, f = _noisy(MULTI_LEAF, 5)
    m = fit_epls(x, f).metrics
    assert abs(m["sg_magnitude"]) < 1.0
    assert 0.0 <= m["russell_comprehensive"] < 1.0
    assert m["mre_p_level"] > 90.0  # m%REs = 10 % P(>90 %) on a 50 N noise
    assert m["mre_level"] == 10.0


def test_bad_input_refused() -> None:
    x = signal1_like()
    with pytest.raises(SignalError):
        fit_epls(x, x[:-1])
    with pytest.raises(SignalError):
        fit_epls(x, x, model="bouc-wen")  # type: ignore[arg-type]


def test_bootstrap_over_branches_matches_jacobian_for_white_noise() -> None:
    """With white noise both uncertainties estimate the same spread; the draws are seeded."""
    x, f = _noisy(MULTI_LEAF, 5)
    fit = fit_epls(x, f, bootstrap=40, seed=2)
    assert fit.bootstrap_rounds == 40 and set(fit.bootstrap) == set(fit.params)
    for key, sd in fit.bootstrap.items():
        assert 0.3 < sd / fit.uncertainty[key] < 3.0, key
    again = fit_epls(x, f, bootstrap=40, seed=2)
    assert again.bootstrap == fit.bootstrap
    assert fit_epls(x, f).bootstrap == {} and fit_epls(x, f).params == fit.params


def test_bootstrap_sees_correlated_error_the_jacobian_misses() -> None:
    """A slow drift on the force (correlated residuals): the Jacobian sigma understates the
    error of the fit, the branch bootstrap does not."""
    x = signal1_like()
    rng = np.random.default_rng(7)
    drift = 300.0 * np.sin(2 * np.pi * 7 * np.arange(x.size) / x.size)
    f = MULTI_LEAF.force(x) + drift + rng.normal(0.0, 50.0, x.size)
    done: list[tuple[int, int]] = []
    fit = fit_epls(x, f, bootstrap=40, progress=lambda i, n: done.append((i, n)))
    assert done[-1] == (40, 40) and len(done) == 40
    for key in ("k", "kL", "kUL", "fy"):
        assert fit.bootstrap[key] > 2.0 * fit.uncertainty[key], key
    err = abs(fit.params["k"] - MULTI_LEAF.k)
    assert err > 3.0 * fit.uncertainty["k"]  # the Jacobian sigma is too small here
    assert err < 3.0 * fit.bootstrap["k"]


def test_bootstrap_refused_on_too_few_branches() -> None:
    x = np.concatenate([np.linspace(0.0, -0.03, 300), np.linspace(-0.03, -0.01, 200)])
    f = MULTI_LEAF.force(x)
    with pytest.raises(SignalError, match="at least 4 branches"):
        fit_epls(x, f, model="elastic-linear", bootstrap=10)
