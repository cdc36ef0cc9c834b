"""Eq A.1, the minimax and least-squares modulus fits, the zero-return check."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rigdaq.errors import CalibrationError
from rigdaq.loadcell.uniaxial import cell_force, fit_youngs_modulus, zero_return_offsets


def calibration_history(n_per_segment: int = 400) -> np.ndarray:
    """A hand-made load history like the thesis's: -39,639 N to +19,819.6 N, reversals, dwells."""
    knots = [0, -10_000, -10_000, -39_639, -20_000, -30_000, 0, 19_819.6, 19_819.6, 5_000, 0]
    return np.concatenate(
        [np.linspace(a, b, n_per_segment, endpoint=False) for a, b in itertools.pairwise(knots)]
    )


def test_cell_force_prismatic():
    # a 10 x 10 mm steel bar at 1000 microstrain carries 20 kN
    assert cell_force(1e-3, 200e9, 1e-4) == pytest.approx(20_000.0)
    np.testing.assert_allclose(cell_force([-1e-3, 2e-3], 207.09e9, 1e-4), [-20_709.0, 41_418.0])


@pytest.mark.parametrize("seed", range(5))
def test_minimax_recovers_e_and_beats_lstsq_in_max_error(seed):
    rng = np.random.default_rng(seed)
    f_ref = calibration_history()
    area, e_true = 0.00010421, 200.41e9  # L3
    noise = rng.normal(0, 5.0, f_ref.size)  # N on the cell, realistic amplifier noise
    strain = (f_ref + noise) / (e_true * area)
    mm = fit_youngs_modulus(strain, f_ref, area)
    ls = fit_youngs_modulus(strain, f_ref, area, method="lstsq")
    assert mm.youngs_modulus == pytest.approx(e_true, rel=1e-3)
    assert ls.youngs_modulus == pytest.approx(e_true, rel=1e-3)
    assert mm.max_error <= ls.max_error
    assert ls.rms_error <= mm.rms_error


@given(
    seed=st.integers(0, 10_000),
    n=st.integers(2, 300),
    scale=st.floats(1e-5, 1e-2),
)
@settings(max_examples=80, deadline=None)
def test_minimax_is_exact_optimum(seed, n, scale):
    """Compare with the LP min t s.t. |a E - F| <= t solved by HiGHS, and with neighbours."""
    rng = np.random.default_rng(seed)
    strain = rng.normal(0, scale, n)
    f = rng.normal(0, 1e4, n)
    if np.ptp(strain) == 0:
        return
    fit = fit_youngs_modulus(strain, f, 1e-4)
    a = strain * 1e-4
    s = 1.0 / np.max(np.abs(a))  # scale E so that HiGHS sees O(1) coefficients
    lp = linprog(
        c=[0, 1],
        A_ub=np.column_stack([np.concatenate([a * s, -a * s]), -np.ones(2 * n)]),
        b_ub=np.concatenate([f, -f]),
        bounds=[(None, None), (0, None)],
        method="highs",
    )
    assert fit.max_error <= lp.fun * (1 + 1e-9) + 1e-9
    g = lambda e: np.max(np.abs(a * e - f))  # noqa: E731
    e = fit.youngs_modulus
    assert g(e) <= g(e * (1 + 1e-7)) and g(e) <= g(e * (1 - 1e-7))


def test_fit_refusals():
    with pytest.raises(CalibrationError, match="flat"):
        fit_youngs_modulus(np.zeros(10), np.linspace(0, 1e4, 10), 1e-4)
    with pytest.raises(CalibrationError, match="samples"):
        fit_youngs_modulus(np.ones(3), np.ones(4), 1e-4)
    with pytest.raises(CalibrationError, match="method"):
        fit_youngs_modulus(np.ones(3), np.ones(3), 1e-4, method="median")  # type: ignore[arg-type]


def test_reversed_polarity_gives_negative_modulus():
    f_ref = calibration_history(50)
    fit = fit_youngs_modulus(-f_ref / (2e11 * 1e-4), f_ref, 1e-4)
    assert fit.youngs_modulus == pytest.approx(-2e11)


def test_zero_return_offsets_per_cycle():
    t = np.linspace(0, 10, 10_001)
    ref = np.where(
        np.sin(2 * np.pi * 0.5 * t) < 0, -20_000 * np.abs(np.sin(2 * np.pi * 0.5 * t)), 0
    )
    ref[:200] = 0
    # offset after each unload decays: 80, 40, 20, ... N
    cyc = np.floor(t * 0.5).astype(int)
    cell = ref + np.where(ref == 0, 80.0 / 2.0**cyc, 0.0)
    off = zero_return_offsets(cell, ref, unloaded_below=50.0)
    assert off.size >= 4
    # one offset per unload after a load: at t = 2, 4, 6 s (cycles 1, 2, 3)
    np.testing.assert_allclose(off[:3], [80 / 2, 80 / 4, 80 / 8], rtol=0.01)
