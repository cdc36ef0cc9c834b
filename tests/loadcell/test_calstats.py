"""Hysteresis, ISO 376-style statistics and the 6x6 matrix calibration of a 6clc."""

import numpy as np
import pytest

from rigdaq.errors import CalibrationError
from rigdaq.loadcell.calstats import NOT_ACCREDITED, hysteresis, iso376_statistics, loading_mask
from rigdaq.loadcell.matrix6 import crosstalk, fit_matrix
from rigdaq.loadcell.sixaxis import SixAxisGeometry


def test_loading_mask():
    r = np.array([0, -10, -20, -20, -10, 0, 10, 10, 5])
    np.testing.assert_array_equal(
        loading_mask(r), [True, True, False, False, False, True, False, False, False]
    )


def test_hysteresis_of_a_known_loop():
    # cell reads 30 N high while loading, 10 N low while unloading: hysteresis 40 N
    up = np.linspace(0, -40_000, 1000)
    down = up[::-1]
    ref = np.concatenate([up, down])
    cell = np.concatenate([up - 30.0, down + 10.0])  # |F| grows on loading: -30 N is "high"
    h = hysteresis(cell, ref, bins=10)
    assert h.max_abs == pytest.approx(40.0)
    # loading minus unloading error in every bin; the turning-point sample blurs its own bin
    np.testing.assert_allclose(h.difference[1:], -40.0)
    assert h.difference[0] == pytest.approx(-40.0, rel=0.02)


def test_iso376_closed_forms():
    f = np.array([10e3, 20e3, 40e3])
    inc = np.array([[10_010, 20_020, 40_040], [10_000, 20_000, 40_000], [9_990, 19_980, 39_960]])
    dec = np.array([[10_050, 20_040, 40_040]])
    s = iso376_statistics(f, inc, dec, zero_before=0.0, zero_after=8.0, full_scale=40e3)
    np.testing.assert_allclose(s.reproducibility, [0.2, 0.2, 0.2], rtol=1e-9)
    np.testing.assert_allclose(
        s.repeatability, [10 / 10_005 * 100, 20 / 20_010 * 100, 40 / 40_020 * 100]
    )
    np.testing.assert_allclose(s.reversibility, [40 / 10_010 * 100, 20 / 20_020 * 100, 0.0])
    assert s.zero == pytest.approx(0.02)
    np.testing.assert_allclose(s.interpolation, 0.0, atol=1e-9)  # readings exactly linear
    assert s.note == NOT_ACCREDITED


def test_iso376_refusals():
    with pytest.raises(CalibrationError, match="series >= 2"):
        iso376_statistics([1.0, 2.0], [[1.0, 2.0]])
    with pytest.raises(CalibrationError, match="non-zero"):
        iso376_statistics([0.0, 2.0], [[0, 2.0], [0, 2.0]])


def test_matrix_fit_recovers_a_perturbed_geometry_and_crosstalk():
    rng = np.random.default_rng(0)
    geo = SixAxisGeometry.symmetric(0.045, 0.035, 0.0825)
    true = SixAxisGeometry.symmetric(0.047, 0.034, 0.0825)  # the real build differs by ~2 mm
    loads = rng.normal(0, 1, (400, 6)) * [2e3, 1e3, 2e4, 200, 500, 100]
    cells = np.linalg.solve(true.matrix, loads.T).T + rng.normal(0, 0.5, (400, 6))
    train, test = slice(0, 300), slice(300, None)
    fit = fit_matrix(cells[train], loads[train])
    np.testing.assert_allclose(fit.matrix, true.matrix, atol=5 * fit.std_error.max() + 1e-6)
    held_fit = np.abs(fit.loads(cells[test]) - loads[test]).max(axis=0)
    held_geo = np.abs(geo.equivalent_loads(cells[test]) - loads[test]).max(axis=0)
    assert np.all(held_fit[3:] < held_geo[3:])  # the moments expose the wrong geometry
    fs = [2e4, 2e4, 5e4, 2e3, 2e3, 2e3]
    k_geo = crosstalk(geo.matrix, true.matrix, fs)
    k_fit = crosstalk(fit.matrix, true.matrix, fs)
    assert np.abs(k_fit).max() < np.abs(k_geo).max() / 10


def test_matrix_fit_refuses_rank_deficient_loads():
    cells = np.zeros((50, 6))
    cells[:, 2] = np.linspace(0, 1e4, 50)  # only the vertical direction exercised
    with pytest.raises(CalibrationError, match="rank"):
        fit_matrix(cells, cells)
