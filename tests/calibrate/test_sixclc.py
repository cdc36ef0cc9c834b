"""The 6clc matrix calibrated as a unit on the virtual rig (Table A.4 load cases)."""

from __future__ import annotations

import numpy as np
import pytest

from rigdaq.calibrate.sixclc import (
    LOAD_CASES,
    calibrate_sixclc,
    load_matrix,
    matrix_text,
    summary,
    write_matrix,
)
from rigdaq.errors import CalibrationError, ConfigError
from rigdaq.loadcell.matrix6 import fit_matrix
from rigdaq.loadcell.sixaxis import SixAxisGeometry

GEO = SixAxisGeometry.symmetric(0.045, 0.035, 0.0825)


def test_table_a4_cases_alone_cannot_fix_the_matrix() -> None:
    """Four single-direction cases span four load directions: the fit is refused."""
    cells, loads = [], []
    for c in LOAD_CASES[:4]:
        f = np.outer(np.linspace(0.1, 1, 50) * c.peak, c.direction)
        cells.append(GEO.cell_forces(f, c.point))
        loads.append(GEO.applied_loads(f, c.point))
    with pytest.raises(CalibrationError, match="do not excite all six"):
        fit_matrix(np.concatenate(cells), np.concatenate(loads))


def test_exact_points_and_geometry_recover_eq_a5() -> None:
    cal = calibrate_sixclc(GEO, point_radius=0.0, geometry_error=0.0, cell_noise=0.01)
    np.testing.assert_allclose(cal.fit.matrix, GEO.matrix, atol=1e-4)
    assert np.all(cal.validation_fitted < 0.1)


def test_geometry_error_with_known_points_fitted_beats_eq_a5() -> None:
    cal = calibrate_sixclc(GEO, point_radius=0.0, geometry_error=1e-3, seed=3)
    np.testing.assert_allclose(cal.fit.matrix, cal.true, atol=5 * cal.fit.std_error.max())
    assert np.all(cal.validation_fitted[3:] < cal.validation_geometric[3:])


def test_uncertain_points_the_fit_cannot_beat_the_geometry() -> None:
    """With points anywhere in the 16 mm tube radius, a fitted matrix absorbs the mounting's
    point errors and validates worse on Mx and My than Eq A.5 (the thesis's suspicion)."""
    cal = calibrate_sixclc(GEO, geometry_error=0.0, seed=0)
    assert np.all(cal.validation_fitted[3:5] > 1.3 * cal.validation_geometric[3:5])
    # forces do not depend on the point: both matrices are as good as the noise
    assert np.all(cal.validation_fitted[:3] < 5.0)
    assert cal.crosstalk_vs_geometric.shape == (6, 6)
    assert "Mx" in summary(cal, "front")


def test_matrix_file_roundtrip_and_never_overwritten(tmp_path) -> None:
    cal = calibrate_sixclc(GEO, samples=20)
    p = tmp_path / "6clc-front.yaml"
    write_matrix(p, matrix_text(cal, "front", "test"))
    np.testing.assert_allclose(load_matrix(p), cal.fit.matrix, rtol=1e-8)
    with pytest.raises(CalibrationError, match="never overwritten"):
        write_matrix(p, matrix_text(cal, "front", "test"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("rigdaq: matrix6/1\nmatrix: [[1, 2]]\n")
    with pytest.raises(ConfigError, match="6 rows"):
        load_matrix(bad)


def test_bad_samples() -> None:
    with pytest.raises(CalibrationError):
        calibrate_sixclc(GEO, samples=1)
