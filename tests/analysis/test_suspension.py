"""Tests of the hanger-force models of Kat (2012) ch. 4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.analysis.suspension import (
    fit_slope,
    front_slope,
    hanger_forces,
    loadcell_spring_force,
    measured_hangers,
    rear_slope,
    six_component_loads,
)
from rigdaq.errors import GeometryError, SignalError

LF, LR = 0.510, 0.478  # Table 2.1, Normal

# Tables 4.1 and 4.2: load [kN], front z [m], front slope [deg], rear z [m], rear slope [deg].
TABLE_4 = [(0.0, 0.0, 19.3, 0.0, 18.4), (25.9, -0.016, 14.0, -0.015, 14.0),
           (51.9, -0.032, 8.5, -0.030, 9.46)]  # fmt: skip


@settings(max_examples=100, deadline=None)
@given(
    st.floats(-1e5, 1e5, allow_nan=False),
    st.floats(0.2, 0.8),
    st.floats(0.2, 0.8),
)
def test_vertical_forces_balance_the_spring_force(fs: float, lf: float, lr: float) -> None:
    r = hanger_forces(fs, lf, lr)
    assert float(r.FzF + r.FzR) == pytest.approx(-fs, rel=1e-12, abs=1e-9)
    # Moment balance about the axle seat.
    assert float(r.FzF * lf - r.FzR * lr) == pytest.approx(0.0, abs=1e-9 * (1 + abs(fs)))
    assert r.model == 1


def test_nearer_hanger_takes_more() -> None:
    r = hanger_forces(-50_000.0, LF, LR)  # rear is nearer at Normal
    assert float(r.FzR) > float(r.FzF) > 0.0
    assert float(r.FzF) == pytest.approx(50_000 * LR / (LF + LR))


def test_model2_at_zero_deflection() -> None:
    fs = np.array([-30_000.0, -10_000.0, 5_000.0])
    r = hanger_forces(fs, LF, LR, z=0.0)
    assert r.model == 2
    assert r.FxF is not None and r.FxR is not None
    np.testing.assert_allclose(r.FxF, r.FzF / math.tan(math.radians(70.7)), rtol=1e-12)
    np.testing.assert_allclose(r.FxR, -r.FzR / math.tan(math.radians(71.6)), rtol=1e-12)
    # The two longitudinal forces point opposite ways for a compressed spring.
    assert np.all(np.sign(r.FxF) == -np.sign(r.FxR))
    # Model 2 keeps Model 1's vertical forces.
    np.testing.assert_allclose(r.FzF, hanger_forces(fs, LF, LR).FzF)


@pytest.mark.parametrize("row", TABLE_4)
def test_model2_at_table_points(row: tuple[float, float, float, float, float]) -> None:
    load_kn, zf, alpha_f, zr, alpha_r = row
    fs = -1e3 * load_kn
    front = hanger_forces(fs, LF, LR, z=zf)
    rear = hanger_forces(fs, LF, LR, z=zr)
    assert front.FxF is not None and rear.FxR is not None
    # The fitted slopes reproduce the table within its spread (0.4 deg), hence rel 3 %.
    expected_f = float(front.FzF) / math.tan(math.radians(90.0 - alpha_f))
    expected_r = -float(rear.FzR) / math.tan(math.radians(90.0 - alpha_r))
    assert float(front.FxF) == pytest.approx(expected_f, rel=0.03, abs=1e-9)
    assert float(rear.FxR) == pytest.approx(expected_r, rel=0.03, abs=1e-9)
    assert float(front_slope(zf)) == pytest.approx(alpha_f, abs=0.5)
    assert float(rear_slope(zr)) == pytest.approx(alpha_r, abs=0.5)


def test_slope_fits_reproduce_eq_4_3_and_4_4() -> None:
    rows = np.array(TABLE_4)
    gain_f, offset_f = fit_slope(rows[:, 1], rows[:, 2])
    gain_r, offset_r = fit_slope(rows[:, 3], rows[:, 4])
    assert gain_f == pytest.approx(337.5, rel=1e-3)
    assert offset_f == pytest.approx(19.3, abs=0.05)
    assert gain_r == pytest.approx(298.0, rel=1e-3)
    assert offset_r == pytest.approx(18.4, abs=0.05)


def test_arrays_broadcast() -> None:
    fs = np.linspace(-50_000, 0, 11)
    z = np.linspace(-0.03, 0, 11)
    r = hanger_forces(fs, LF, LR, z=z)
    assert r.FzF.shape == r.FxF.shape == (11,)  # type: ignore[union-attr]
    r2 = hanger_forces(-1000.0, LF, LR, z=z)
    assert r2.FzF.shape == (11,)


def test_six_component_loads() -> None:
    loads = six_component_loads([100.0], [1000.0], [0.01, 0.02, 0.085])
    np.testing.assert_allclose(loads, [[100.0, 0.0, 1000.0, 20.0, 0.085 * 100 - 0.01 * 1000, -2.0]])


def test_errors() -> None:
    with pytest.raises(GeometryError):
        hanger_forces(1.0, 0.0, 0.5)
    with pytest.raises(SignalError):
        fit_slope([0.0, 0.0], [1.0, 2.0])


@given(
    st.floats(-1e5, 1e5, allow_nan=False),
    st.floats(0.1, 1.0),
    st.floats(0.1, 1.0),
)
def test_loadcell_spring_force_inverts_eq_4_1_4_2(fs: float, lf: float, lr: float) -> None:
    """The 6clcs measuring Model 1's hanger forces give back the spring force: -(FzF + FzR)."""
    h = hanger_forces(fs, lf=lf, lr=lr)
    front = np.array([11.0, 0.5, float(h.FzF), 1.0, 2.0, 3.0])  # Fx, Fy, Fz, Mx, My, Mz
    rear = np.array([-7.0, 0.25, float(h.FzR), 4.0, 5.0, 6.0])
    assert loadcell_spring_force(front, rear) == pytest.approx(fs, rel=1e-12, abs=1e-9)
    assert measured_hangers(front, rear).tolist() == [11.0, float(h.FzF), -7.0, float(h.FzR)]
    both = loadcell_spring_force(np.stack([front, front]), np.stack([rear, rear]))
    assert both.shape == (2,) and measured_hangers(
        np.stack([front] * 3), np.stack([rear] * 3)
    ).shape == (3, 4)
