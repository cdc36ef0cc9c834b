"""6clc: Eq A.4 = Eq A.5(Eq A.6(FA)), application point recovery (Eq A.8-A.12), refusals."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rigdaq.errors import GeometryError
from rigdaq.loadcell.sixaxis import SixAxisGeometry

THESIS = SixAxisGeometry.symmetric(0.045, 0.035, 0.0825)
forces = arrays(np.float64, 3, elements=st.floats(-5e4, 5e4))
points = arrays(np.float64, 3, elements=st.floats(-0.15, 0.15))


def test_symmetric_matrix_matches_eq_a6():
    d1, d2, d3 = 0.045, 0.035, 0.0825
    expected = [
        [1, 1, 0, 0, 0, 0],
        [0, 0, 1, 0, 0, 0],
        [0, 0, 0, 1, 1, 1],
        [0, 0, d2, 0, -d1, d1],
        [-d2, -d2, 0, d3, -d3, -d3],
        [-d1, d1, d2, 0, 0, 0],
    ]
    np.testing.assert_array_equal(THESIS.matrix, expected)
    # det(A) = (dX1y + dX2y) * (dZ1x + dZ23x) * (dZ2y + dZ3y) for this block structure
    assert THESIS.determinant == pytest.approx((2 * d1) * (2 * d3) * (2 * d1), rel=1e-12)


def test_equivalent_loads_eq_a5_by_hand():
    x = np.array([100.0, 200.0, 300.0, 400.0, 500.0, 600.0])
    d1, d2, d3 = 0.045, 0.035, 0.0825
    fx, fy, fz, mx, my, mz = THESIS.equivalent_loads(x)
    assert (fx, fy, fz) == (300.0, 300.0, 1500.0)
    assert mx == pytest.approx(d2 * 300 - d1 * 500 + d1 * 600)
    assert my == pytest.approx(-d2 * 300 + d3 * 400 - d3 * 1100)
    assert mz == pytest.approx(-d1 * 100 + d1 * 200 + d2 * 300)


def test_thesis_verification_example():
    """FAx = 200 sin, FAy = 150 sin, FAz = 2000 sin N at [0, 0.001, 0.085] m (App. A.2)."""
    t = np.linspace(0, 2, 401)
    s = np.sin(2 * np.pi * 1.0 * t)
    fa = np.stack([200 * s, 150 * s, 2000 * s], axis=-1)
    p = [0.0, 0.001, 0.085]
    np.testing.assert_allclose(
        THESIS.equivalent_loads(THESIS.cell_forces(fa, p)), THESIS.applied_loads(fa, p), atol=1e-9
    )


@given(f=forces, p=points)
@settings(max_examples=200, deadline=None)
def test_a5_of_a6_equals_a4(f, p):
    loads = THESIS.applied_loads(f, p)
    np.testing.assert_allclose(THESIS.equivalent_loads(THESIS.cell_forces(f, p)), loads, atol=1e-6)


@given(
    dist=arrays(np.float64, 9, elements=st.floats(0.01, 0.2)),
    f=forces,
    p=points,
)
@settings(max_examples=100, deadline=None)
def test_general_geometry_round_trip(dist, f, p):
    g = SixAxisGeometry(*dist)
    np.testing.assert_allclose(
        g.equivalent_loads(g.cell_forces(f, p)), g.applied_loads(f, p), atol=1e-5
    )


@pytest.mark.parametrize(
    ("axis", "point", "direction"),
    [
        ("z", [0.0, 0.0, 0.085], [0.05, 0.03, -1.0]),  # load case 1 (with a small tilt)
        ("z", [0.0475, 0.04, 0.085], [0.02, -0.04, -1.0]),  # load case 2
        ("x", [0.0575, -0.0175, 0.101], [-1.0, 0.05, 0.1]),  # load case 4
        ("y", [0.035, -0.0175, 0.115], [0.05, 1.0, -0.1]),  # load case 3
    ],
)
def test_application_point_recovered_exactly(axis, point, direction):
    amp = np.linspace(0, 20_000, 200)[:, None]
    fa = amp * np.asarray(direction)
    cells = THESIS.cell_forces(fa, point)
    known = {"x": point[0], "y": point[1], "z": point[2]}[axis]
    ap = THESIS.application_point(cells, axis, known)
    np.testing.assert_allclose(ap.point, point, atol=1e-12)
    assert abs(ap.residual_mean) < 1e-9 and ap.residual_std < 1e-9


def test_moving_point_leaves_a_residual():
    n = 400
    amp = np.linspace(1000, 20_000, n)[:, None]
    fa = amp * np.array([0.1, 0.2, -1.0])
    dx = np.linspace(-0.01, 0.01, n)  # the point slides 20 mm along x during the record
    pts = np.stack([dx, np.zeros(n), np.full(n, 0.085)], axis=-1)
    cells = THESIS.cell_forces(fa, pts)
    ap = THESIS.application_point(cells, "z", 0.085)
    assert ap.residual_std > 1.0  # N.m


def test_singular_geometry_refused():
    with pytest.raises(GeometryError, match="singular"):
        SixAxisGeometry(0.045, -0.045, 0.035, 0.035, 0.035, 0.08, 0.08, 0.045, 0.045)
    with pytest.raises(GeometryError, match="cond"):
        SixAxisGeometry.symmetric(1e-9, 0.035, 0.0825)


def test_condition_number_reported():
    assert 1 < THESIS.condition_number < 100
