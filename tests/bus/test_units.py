"""Cell channels in every unit: bridge ratios, strains, forces and two-point-scaled digits enter
the chain (ratio -> strain -> Eq A.1 force -> Eq A.5 loads) where their quantity is."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.bus.pipeline import Converter, SixAxisSpec
from rigdaq.errors import ConfigError
from rigdaq.loadcell.bridge import ratio_from_strain
from rigdaq.loadcell.sixaxis import SixAxisGeometry
from rigdaq.loadcell.units import CELL_UNITS, CellInput, cell_input

GF, NU, E, A = 2.1, 0.3, 200e9, 1e-4
CELLS = ("X1", "X2", "Y", "Z1", "Z2", "Z3")


def test_units_table() -> None:
    assert cell_input("mV/V") == CellInput("ratio", 1e-3)
    assert cell_input("ue") == cell_input("um/m") == CellInput("strain", 1e-6)
    assert cell_input("kN") == CellInput("force", 1e3)
    assert {q for q, _ in CELL_UNITS.values()} == {"ratio", "strain", "force"}
    with pytest.raises(KeyError):
        cell_input("degC")
    with pytest.raises(ConfigError):
        Converter(CELLS, GF, NU, E, A, inputs=[CellInput("volts")] * 6)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-4e4, 4e4), min_size=1, max_size=20),
    st.sampled_from(["V/V", "mV/V", "uV/V", "m/m", "um/m", "ue", "N", "kN", "digits"]),
)
def test_every_unit_gives_the_same_force(forces, unit) -> None:
    """One cell force, measured as each unit (digits: 1 digit = 1 nV/V, zero at 1000 digits),
    converts to that force and to the same Eq A.5 loads as the V/V reference."""
    f = np.array(forces)
    strain = f / (E * A)  # Eq A.1 inverted
    ratio = ratio_from_strain(strain, GF, NU)
    if unit == "digits":
        measured, inp = ratio / 1e-9 + 1000.0, CellInput("ratio", 1e-9, -1000.0 * 1e-9)
    else:
        inp = cell_input(unit)
        base = {"ratio": ratio, "strain": strain, "force": f}[inp.quantity]
        measured = base / inp.gain
    geometry = SixAxisGeometry.symmetric(0.045, 0.035, 0.0825)
    six = [SixAxisSpec("front", geometry, CELLS)]
    none = {"displacement": None, "actuator_force": None}
    ref = Converter(CELLS, GF, NU, E, A, six, **none)
    mixed = Converter(CELLS, GF, NU, E, A, six, inputs=[inp, *[CellInput()] * 5], **none)
    cols = {c: ratio for c in CELLS}
    out_ref = ref.convert(cols)
    out = mixed.convert({**cols, "X1": measured})
    np.testing.assert_allclose(out.force[:, 0], f, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out.strain[:, 0], strain, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(out.loads["front"], out_ref.loads["front"], rtol=1e-9, atol=1e-6)
    if inp.quantity == "ratio":
        np.testing.assert_allclose(out.ratio[:, 0], ratio, rtol=1e-9, atol=1e-18)
    else:
        assert np.isnan(out.ratio[:, 0]).all()
