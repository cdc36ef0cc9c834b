"""Rig and calibration files: shipped ones load; every refusal names file, key and expectation."""

import shutil
from pathlib import Path

import pytest
import yaml

from rigdaq.config import HANGER_POSITIONS, load_calibration, load_rig
from rigdaq.errors import ConfigError

from ..thesis import TABLE_A3

ROOT = Path(__file__).resolve().parents[2]
RIGS = sorted(p for p in (ROOT / "rigs").glob("*.yaml") if "rigdaq: rig/1" in p.read_text())


@pytest.fixture
def lab(tmp_path):
    """A copy of rigs/ and calibration/ to break."""
    shutil.copytree(ROOT / "rigs", tmp_path / "rigs")
    shutil.copytree(ROOT / "calibration", tmp_path / "calibration")
    return tmp_path


def edit(path: Path, change) -> Path:
    data = yaml.safe_load(path.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def refused(path, *fragments):
    with pytest.raises(ConfigError) as err:
        load_rig(path)
    msg = str(err.value)
    for f in fragments:
        assert f in msg, msg
    return err.value


@pytest.mark.parametrize("rig", RIGS, ids=lambda p: p.stem)
def test_shipped_rigs_load(rig):
    r = load_rig(rig)
    assert r.cells == ("L1", "L2", "L3", "L4", "L5", "L6", "L7", "L8", "L9", "L10", "L12", "L13")
    assert (r.hangers.front, r.hangers.rear) == HANGER_POSITIONS["Normal"] == (0.510, 0.478)
    assert r.limits.cell_force == pytest.approx(5000 * 9.80665)
    assert r.loadcells[0].geometry.matrix[3, 2] == pytest.approx(0.035)


def test_shipped_calibrations_carry_thesis_values():
    for i in range(1, 14):
        c = load_calibration(ROOT / "calibration" / f"L{i}.yaml")
        if c.cell == "L11":
            assert c.youngs_modulus is None and not c.usable
        else:
            assert c.youngs_modulus == pytest.approx(TABLE_A3[c.cell] * 1e9)
    l1 = load_calibration(ROOT / "calibration" / "L1.yaml")
    assert l1.area_nominal and l1.area == pytest.approx(1e-4)
    l2 = load_calibration(ROOT / "calibration" / "L2.yaml")
    assert l2.area == pytest.approx(0.00010754) and l2.dimensions == pytest.approx(
        (0.01037, 0.01037)
    )


def test_missing_file(lab):
    refused(lab / "rigs" / "nope.yaml", "nope.yaml", "an existing file")


def test_missing_calibration_file(lab):
    (lab / "calibration" / "L4.yaml").unlink()
    refused(lab / "rigs" / "multileaf-spring-only.yaml", "L4.yaml", "existing file")


def test_cell_without_modulus_refused(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["loadcells"]["rear"]["cells"].update(Z2="L11"),
    )
    refused(
        rig,
        "multileaf-spring-only.yaml",
        "loadcells.rear.cells.Z2",
        "L11",
        "calibrated Young's modulus",
    )


def test_cell_assigned_twice_refused(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["loadcells"]["rear"]["cells"].update(X1="L3"),
    )
    refused(rig, "loadcells.rear.cells.X1", "'L3'", "loadcells.front.cells.Y")


def test_unknown_key_refused(lab):
    rig = edit(lab / "rigs" / "multileaf-spring-only.yaml", lambda d: d["limits"].update(speed=1))
    refused(rig, "limits.speed", "one of the keys")


def test_wrong_unit_refused(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["limits"].update(cell_force="5000 mm"),
    )
    refused(rig, "limits.cell_force", "'5000 mm'", "force in N", "kN")


def test_wrong_type_refused(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["amplifier"].update(gauge_factor=[2.1]),
    )
    refused(rig, "amplifier.gauge_factor", "[2.1]")
    rig = edit(rig, lambda d: d["amplifier"].update(gauge_factor=2.1, bridge="eighth"))
    refused(rig, "amplifier.bridge", "full-poisson")


def test_wrong_calibration_unit_refused(lab):
    edit(lab / "calibration" / "L5.yaml", lambda d: d.update(youngs_modulus="211 N"))
    refused(
        lab / "rigs" / "multileaf-spring-only.yaml", "L5.yaml", "youngs_modulus", "'211 N'", "GPa"
    )


def test_calibration_named_for_other_cell_refused(lab):
    edit(lab / "calibration" / "L5.yaml", lambda d: d.update(cell="L6"))
    refused(lab / "rigs" / "multileaf-spring-only.yaml", "L5.yaml", "cell", "'L5'")


def test_singular_geometry_refused(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["loadcells"]["front"].update(
            geometry={"symmetric": {"d1": 1e-9, "d2": 0.035, "d3": 0.0825}}
        ),
    )
    refused(rig, "loadcells.front.geometry", "singular or badly conditioned")


def test_inverted_pair_refused(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["limits"].update(stroke=["10 mm", "-80 mm"]),
    )
    refused(rig, "limits.stroke", "low < high")


def test_unknown_dbc_signal_refused(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["can"]["channels"]["L1"].update(signal="ch_z"),
    )
    refused(rig, "can.channels.L1.signal", "ch_z", "BRIDGE_F1")


def test_missing_dbc_refused(lab):
    (lab / "rigs" / "rigdaq.dbc").unlink()
    refused(lab / "rigs" / "multileaf-spring-only.yaml", "can.buses.rig.dbc", "DBC")


def test_hanger_position_by_name(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d.update(hangers={"position": "Pos3"}),
    )
    r = load_rig(rig)
    assert r.hangers.loaded_length == pytest.approx(0.948)  # digest Decision: 908 is a typo
    edit(rig, lambda d: d.update(hangers={"position": "Pos9"}))
    refused(rig, "hangers.position", "Normal")


def test_malformed_yaml_refused(lab):
    p = lab / "rigs" / "bad.yaml"
    p.write_text("rigdaq: rig/1\nname: [unclosed\n")
    refused(p, "bad.yaml", "valid YAML")


def test_calibration_override_dir(lab):
    edit(lab / "calibration" / "L2.yaml", lambda d: d.update(youngs_modulus="200 GPa"))
    r = load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml", calibration_dir=lab / "calibration")
    assert r.calibrations["L2"].youngs_modulus == 200e9


def test_write_calibration_keeps_history(lab):
    from rigdaq.config.calwrite import proposed_change, write_calibration

    path = lab / "calibration" / "L4.yaml"
    change = proposed_change(path, "L4", 212e9, 0.00009604)
    assert change.old_modulus == pytest.approx(211.54e9)
    assert change.stiffness_change == pytest.approx(212 / 211.54 - 1)
    assert "211.540 GPa -> 212.000 GPa" in change.describe()
    new = write_calibration(
        path,
        "L4",
        212e9,
        0.00009604,
        method="minimax",
        source="rigdaq calibrate (virtual)",
        date="2026-12-14",
    )
    assert new.youngs_modulus == pytest.approx(212e9)
    assert new.dimensions == pytest.approx((0.00981, 0.00979))
    assert [h.youngs_modulus for h in new.history] == [pytest.approx(211.54e9)]
    again = write_calibration(
        path, "L4", 213e9, 0.00009604, method="lstsq", source="s", date="2026-12-15"
    )
    assert [h.youngs_modulus / 1e9 for h in again.history] == [
        pytest.approx(211.54),
        pytest.approx(212),
    ]
    assert not list(path.parent.glob(".calwrite-*"))


def _matrix_file(path, matrix):
    path.write_text(
        yaml.safe_dump({"rigdaq": "matrix6/1", "loadcell": "front", "matrix": matrix.tolist()})
    )
    return path


def test_fitted_matrix_replaces_eq_a5(lab):
    import numpy as np

    geo = load_rig(lab / "rigs" / "multileaf-spring-only.yaml").loadcells[0].geometry.matrix
    _matrix_file(lab / "calibration" / "6clc-front.yaml", geo * 1.01)
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["loadcells"]["front"].update(matrix="../calibration/6clc-front.yaml"),
    )
    r = load_rig(rig)
    front, rear = r.loadcells
    np.testing.assert_allclose(front.measurement_matrix, geo * 1.01)
    np.testing.assert_array_equal(rear.measurement_matrix, rear.geometry.matrix)
    assert front.matrix_path.name == "6clc-front.yaml"


def test_fitted_matrix_refusals(lab):
    rig = edit(
        lab / "rigs" / "multileaf-spring-only.yaml",
        lambda d: d["loadcells"]["front"].update(matrix="../calibration/none.yaml"),
    )
    refused(rig, "loadcells.front.matrix", "an existing matrix6/1 file")
    (lab / "calibration" / "none.yaml").write_text("rigdaq: matrix6/1\nmatrix: [[1, 2], [3, 4]]\n")
    refused(rig, "none.yaml", "matrix", "6 rows of 6 finite numbers")
