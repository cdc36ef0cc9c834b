"""The cells' conversion chain (rigdaq.loadcell.chain) against closed forms: full Poisson bridge
eps = 2 r / (GF (1 + nu)), Eq A.1 F = eps E A, Eq A.5 loads = A x."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rigdaq.loadcell.bridge import ratio_from_strain
from rigdaq.loadcell.chain import cell_chain, equivalent_loads
from rigdaq.loadcell.sixaxis import SixAxisGeometry

GF, NU = 2.1, 0.29  # thesis amplifier setting and cell steel (Table A.1)
E = np.array([2.05e11, 2.1e11, 1.98e11])  # [Pa], one per cell
A = np.array([1.2e-4, 1.0e-4, 0.8e-4])  # [m^2]
finite = st.floats(-1e-3, 1e-3, allow_nan=False)


@given(arrays(np.float64, (7, 3), elements=finite))
def test_ratio_cells_closed_form(ratio: np.ndarray) -> None:
    c = cell_chain(ratio, GF, NU, E, A)
    strain = 2 * ratio / (GF * (1 + NU))
    np.testing.assert_allclose(c.strain, strain, rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(c.force, strain * E * A, rtol=1e-14, atol=1e-300)
    np.testing.assert_array_equal(c.ratio, ratio)


def test_thesis_cell_numbers() -> None:
    """1 mV/V on the thesis bridge (GF 2.1, nu 0.29) is 738.3 ue; on a 1 cm^2 steel cell of
    E = 205 GPa that is 15.14 kN."""
    c = cell_chain([[1e-3]], GF, NU, 2.05e11, 1e-4)
    assert c.strain[0, 0] == pytest.approx(2e-3 / (2.1 * 1.29), rel=1e-15)
    assert c.strain[0, 0] == pytest.approx(738.34e-6, rel=1e-4)
    assert c.force[0, 0] == pytest.approx(15135.9, rel=1e-4)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (5, 3), elements=st.floats(-50e3, 50e3)))
def test_every_quantity_gives_the_same_force(force: np.ndarray) -> None:
    """A force measured as a ratio, a strain or a force enters the chain where it is and
    comes out as the same force (and the same strain)."""
    strain = force / (E * A)
    ratio = ratio_from_strain(strain, GF, NU)
    mixed = np.column_stack([ratio[:, 0], strain[:, 1], force[:, 2]])
    c = cell_chain(mixed, GF, NU, E, A, quantity=("ratio", "strain", "force"))
    np.testing.assert_allclose(c.force, force, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(c.strain, strain, rtol=1e-12, atol=1e-20)
    assert np.isnan(c.ratio[:, 1:]).all() and np.array_equal(c.ratio[:, 0], ratio[:, 0])
    np.testing.assert_array_equal(c.force[:, 2], force[:, 2])  # a force passes untouched


def test_per_cell_bridge_constants() -> None:
    r = np.array([[1e-3, 1e-3]])
    c = cell_chain(r, [2.0, 2.1], [0.3, 0.29], 2e11, 1e-4)
    np.testing.assert_allclose(c.strain[0], [2e-3 / (2.0 * 1.3), 2e-3 / (2.1 * 1.29)], rtol=1e-15)


def test_bad_quantity_and_shape() -> None:
    with pytest.raises(ValueError, match="quantity"):
        cell_chain([[1.0]], GF, NU, 2e11, 1e-4, quantity="volts")
    with pytest.raises(ValueError, match="cells"):
        cell_chain([1.0, 2.0], GF, NU, 2e11, 1e-4)


@given(arrays(np.float64, (4, 6), elements=st.floats(-1e5, 1e5)))
def test_equivalent_loads_eq_a5_closed_form(x: np.ndarray) -> None:
    """Eq A.5 of the thesis's symmetric 6clc: Fx = X1 + X2, Fy = Y, Fz = Z1 + Z2 + Z3,
    Mx = d2 Y + d1 (Z3 - Z2), My = -d2 (X1 + X2) + d3 (Z1 - Z2 - Z3), Mz = d1 (X2 - X1) + d2 Y."""
    d1, d2, d3 = 0.045, 0.035, 0.0825
    g = SixAxisGeometry.symmetric(d1, d2, d3)
    x1, x2, y, z1, z2, z3 = x.T
    expect = np.column_stack(
        [
            x1 + x2,
            y,
            z1 + z2 + z3,
            d2 * y + d1 * (z3 - z2),
            -d2 * (x1 + x2) + d3 * (z1 - z2 - z3),
            d1 * (x2 - x1) + d2 * y,
        ]
    )
    got = equivalent_loads(x, g.matrix)
    np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-7)
    np.testing.assert_array_equal(got, g.equivalent_loads(x))
    with pytest.raises(ValueError, match="6x6"):
        equivalent_loads(x, np.eye(5))
