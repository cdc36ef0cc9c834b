"""Simulation truth files: thesis values, units, validation errors naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rigdaq.config.truth import load_truth, truth_from_dict
from rigdaq.errors import ConfigError

from ..thesis import TABLE_A1, TABLE_A3

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "rigs" / "sim"


@pytest.mark.parametrize("name", ["multileaf", "parabolic"])
def test_cells_are_the_thesis_values(name):
    t = load_truth(SIM / f"{name}.sim.yaml")
    for cell, e in TABLE_A3.items():
        assert t.cells[cell].youngs_modulus == pytest.approx(e * 1e9, rel=1e-12)
    for cell, a in TABLE_A1.items():
        assert t.cells[cell].area == a
    assert t.cells["L1"].area == 1e-4
    assert [c.name for c in t.front.cells] == ["L1", "L2", "L3", "L4", "L5", "L6"]
    assert [c.name for c in t.rear.cells] == ["L7", "L8", "L9", "L10", "L12", "L13"]


def test_points_geometry_and_spans():
    t = load_truth(SIM / "multileaf.sim.yaml")
    assert t.front.point == (-0.0057, -0.00108, 0.085)  # Table A.8 case 1
    assert t.rear.point == (-0.00465, 0.00327, 0.085)  # Table A.9 case 1
    assert (t.front.d1, t.front.d2, t.front.d3) == pytest.approx((0.045, 0.035, 0.0825))
    assert (t.suspension.lf, t.suspension.lr) == pytest.approx((0.510, 0.478))
    assert t.actuator.heartbeat_timeout == pytest.approx(0.05)


def test_springs():
    ml = load_truth(SIM / "multileaf.sim.yaml").spring
    pb = load_truth(SIM / "parabolic.sim.yaml").spring
    assert ml.model == "elastic-nonlinear" and ml.fy == pytest.approx(0.869)
    assert ml.kL * -0.032 == pytest.approx(-50e3, rel=0.01)
    assert pb.model == "elastic-linear" and pb.fy is None


def _data() -> dict:
    return yaml.safe_load((SIM / "multileaf.sim.yaml").read_text())


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda d: d["cells"]["L4"].update(youngs_modulus="200 mm"), "cells.L4.youngs_modulus"),
        (lambda d: d["spring"].update(kUL=9e6), "spring"),
        (lambda d: d["spring"].update(fy=1.5), "spring.fy"),
        (lambda d: d["six_axis"]["front"].update(cells=["L1", "L2"]), "six_axis.front.cells"),
        (lambda d: d["six_axis"]["rear"].update(cells=["L7"] * 5 + ["L99"]), "six_axis.rear.cells"),
        (lambda d: d["actuator"].update(stroke=["10 mm", "20 mm"]), "actuator.stroke"),
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d["bridge"].update(noise=-1.0), "bridge.noise"),
    ],
)
def test_bad_values_name_the_key(edit, key):
    d = _data()
    edit(d)
    with pytest.raises(ConfigError) as err:
        truth_from_dict(d, "x.sim.yaml")
    assert err.value.key == key
    assert "x.sim.yaml" in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError):
        load_truth(tmp_path / "none.sim.yaml")
