"""Bridge ratio <-> strain: each configuration against the exact Wheatstone output."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.loadcell.bridge import (
    BRIDGE_TYPES,
    bridge_output,
    ratio_from_strain,
    shunt_check,
    shunt_ratio,
    shunt_ratio_approx,
    strain_from_ratio,
)

GF, NU = 2.1, 0.3


def arms(bridge: str, eps: float, rho: float = 0.0) -> np.ndarray:
    """dR/R of the four arms (three-wire leads add rho to each active arm and its neighbour)."""
    g = GF * eps
    x = {
        "quarter-I": [g, 0, 0, 0],
        "quarter-II": [g, 0, 0, 0],  # the dummy (Poisson-free, temperature) gauge is unstrained
        "half-I": [g, -NU * g, 0, 0],
        "half-II": [g, -g, 0, 0],
        "full-I": [g, -g, g, -g],
        "full-II": [g, -g, NU * g, -NU * g],
        "full-III": [g, -NU * g, g, -NU * g],
    }[bridge]
    x = np.array(x, dtype=float)
    if rho:
        # three-wire: one lead in each of arms 1 and 2 (resistance RL = rho Rg each)
        x[:2] = x[:2] / (1 + rho)
    return x


def test_thesis_formula():
    # eps = 2 (Vo/Vex) / (GF (1 + nu))  (Kat 2012, App. A.1)
    r = np.array([-3e-3, 1e-4, 2.5e-3])
    np.testing.assert_allclose(strain_from_ratio(r, GF, NU), 2 * r / (GF * (1 + NU)), rtol=1e-15)


@pytest.mark.parametrize("bridge", [b for b in BRIDGE_TYPES if b != "full-poisson"])
@given(eps=st.floats(-3e-3, 3e-3))
@settings(max_examples=60, deadline=None)
def test_exact_against_wheatstone(bridge, eps):
    r = bridge_output(arms(bridge, eps))
    assert strain_from_ratio(r, GF, NU, bridge=bridge) == pytest.approx(eps, rel=1e-9, abs=1e-14)
    assert ratio_from_strain(eps, GF, NU, bridge=bridge) == pytest.approx(r, rel=1e-9, abs=1e-14)


@pytest.mark.parametrize("bridge", ["quarter-I", "half-I", "half-II"])
@given(eps=st.floats(-3e-3, 3e-3), rho=st.floats(0.0, 0.05))
@settings(max_examples=60, deadline=None)
def test_lead_resistance_three_wire(bridge, eps, rho):
    r = bridge_output(arms(bridge, eps, rho))
    got = strain_from_ratio(
        r, GF, NU, bridge=bridge, lead_resistance=rho * 350, gauge_resistance=350
    )
    assert got == pytest.approx(eps, rel=1e-9, abs=1e-14)


def test_full_poisson_is_first_order_of_exact():
    r = 3e-3
    lin = strain_from_ratio(r, GF, NU)
    exact = strain_from_ratio(r, GF, NU, bridge="full-III")
    assert exact / lin - 1 == pytest.approx(r * (1 - NU) / (1 + NU), rel=1e-2)


def test_refusals():
    with pytest.raises(ValueError, match="valid:"):
        strain_from_ratio(1e-3, GF, NU, bridge="eighth")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="lead-resistance"):
        strain_from_ratio(1e-3, GF, NU, bridge="full-III", lead_resistance=1.0)


def test_shunt_exact_vs_approximate():
    rg = 350.0
    for rs in (59_650.0, 100_000.0, 174_650.0):
        exact, approx = shunt_ratio(rg, rs), shunt_ratio_approx(rg, rs)
        # exact equals the Wheatstone output with one arm shunted
        x = rg * rs / (rg + rs) / rg - 1
        assert exact == pytest.approx(float(bridge_output([x, 0, 0, 0])), rel=1e-12)
        assert exact / approx == pytest.approx(1 / (1 + rg / (2 * rs)), rel=1e-12)
        assert shunt_check(exact, rg, rs)[0]
        ok, rel = shunt_check(approx, rg, rs, tolerance=1e-4)
        assert not ok and rel == pytest.approx(rg / (2 * rs), rel=1e-9)
