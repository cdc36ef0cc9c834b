"""CiA 404 scaling held by the node: the CiA 303-2 unit codes (pure), the pairing of an input
with its 0x6131/0x6132 subindex, and the CANopen master's check at start against served nodes
on the virtual bus (checked, refused when changed by SDO, not reported, not in the EDS)."""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.open import open_bus
from rigdaq.canmodel.pdo import PdoEntry
from rigdaq.canmodel.scaling import (
    NOT_IN_EDS,
    NOT_REPORTED,
    UNITS,
    check,
    digits_of,
    scaling_objects,
    unit_code,
    unit_matches,
    unit_text,
)
from rigdaq.config import load_rig
from rigdaq.config.can import on_channel
from rigdaq.errors import BusError, ConfigError
from rigdaq.loadcell.units import CELL_UNITS
from rigdaq.sim.canopen_node import SimulatedNode

from ..canopen_rig import EDS, RIG, ROOT, rig_text, write_rig

_ids = itertools.count()

# unit -> its CiA 303-2 code: prefix byte (signed power of ten), numerator, denominator, 0
CODES = {
    "V/V": 0x00000000,
    "mV/V": 0xFD000000,
    "uV/V": 0xFA000000,
    "m/m": 0x00000000,
    "um/m": 0xFA000000,
    "ue": 0xFA000000,
    "N": 0x00210000,
    "kN": 0x03210000,
}


@pytest.fixture
def channel(request: pytest.FixtureRequest) -> str:
    return f"scale-{request.node.name}-{next(_ids)}"


@pytest.mark.parametrize(("unit", "code"), CODES.items())
def test_each_cell_unit_has_its_cia_303_2_code(unit, code) -> None:
    assert unit_code(unit) == code
    assert unit_matches(code, unit)


def test_every_cell_unit_of_the_decoder_has_a_code() -> None:
    assert set(UNITS) == set(CELL_UNITS)


@pytest.mark.parametrize(
    ("code", "text"),
    [
        (0x00000000, "dimensionless (V/V, m/m)"),
        (0xFD000000, "dimensionless x 10^-3 (mV/V, mm/m)"),
        (0xFA000000, "dimensionless x 10^-6 (uV/V, um/m)"),
        (0xFD262600, "mV/V"),  # the ratio written out: V over V (bits 15-8 the denominator)
        (0xFA010100, "um/m"),
        (0x00210000, "N"),
        (0x03210000, "kN"),
        (0x00260000, "V"),
        (0xFD010000, "mm"),
    ],
)
def test_codes_decode_to_their_unit(code, text) -> None:
    assert unit_text(code) == text


def test_a_ratio_written_out_is_the_same_unit_and_a_quantity_is_not_another() -> None:
    assert unit_matches(0xFD262600, "mV/V") and unit_matches(0xFA010100, "um/m")
    assert not unit_matches(0xFD010100, "mV/V")  # mm/m written out is a strain, not mV/V
    assert not unit_matches(0xFA000000, "mV/V")  # the scale differs
    assert not unit_matches(0x00210000, "kN") and not unit_matches(0x03210000, "mV/V")
    assert not unit_matches(0x00260000, "V/V")  # volt is not a ratio


@pytest.mark.parametrize(
    ("code", "why"),
    [
        (0x00410300, "unit index 0x41 unknown to rigdaq"),
        (0x00210001, "bits 7-0 are reserved"),
        (0x7F210000, "prefix 10^127 unknown to rigdaq"),
        (0xFD000300, "unit index 0x03 unknown"),
        (2**32, "not an UNSIGNED32"),
    ],
)
def test_unknown_codes_are_refused_naming_them(code, why) -> None:
    with pytest.raises(ValueError, match=re.escape(why)):
        unit_text(code)
    with pytest.raises(ValueError, match=re.escape(why)):
        unit_matches(code, "mV/V")


def test_a_unit_without_a_code_is_refused_naming_it() -> None:
    for unit in ("degC", "", "bar"):
        with pytest.raises(ValueError, match=f"unit {unit!r} has no CiA 303-2 code"):
            unit_code(unit)


@given(st.sampled_from(sorted(UNITS)))
def test_code_of_a_unit_decodes_back_to_it(unit) -> None:
    code = unit_code(unit)
    assert unit_matches(code, unit)
    power, num, _ = UNITS[unit]
    text = unit_text(code)
    if num == 0x21:
        assert text == unit
    else:
        assert f"10^{power}" in text if power else text.startswith("dimensionless (")


@given(st.integers(0, 12))
def test_digits_of_a_power_of_ten(d) -> None:
    assert digits_of(10.0**-d) == d


def test_digits_of_other_factors() -> None:
    assert digits_of(0.5) is None and digits_of(0.0) is None and digits_of(10.0) is None


def entry(index: int = 0x9130, sub: int = 2, unit: str = "mV/V", factor: float = 1e-6):
    return PdoEntry(index, sub, f"AI_Input_PV_{sub}", 32, 0x04, factor=factor, unit=unit)


def test_an_integer_input_pairs_with_its_unit_and_digits_subindex() -> None:
    assert scaling_objects(entry(0x9130, 4)) == ((0x6131, 4), (0x6132, 4))
    assert scaling_objects(entry(0x7130, 1)) == ((0x6131, 1), (0x6132, 1))
    assert scaling_objects(entry(0x6130, 1)) is None  # REAL32: no digits
    assert scaling_objects(entry(0x2000, 1)) is None  # not an AI Input PV


def test_check_outcomes() -> None:
    e = entry()
    assert check(e, 0xFD000000, 6) == "checked: mV/V, 6 digits"
    assert check(e, 0xFD262600, 6) == "checked: mV/V, 6 digits"
    assert check(e, NOT_REPORTED, NOT_REPORTED) == "not reported by the node"
    assert check(e, NOT_IN_EDS, NOT_IN_EDS) == "not in the EDS"
    assert check(e, 0xFD000000, NOT_REPORTED) == "checked: mV/V, digits not reported by the node"
    assert check(e, NOT_IN_EDS, 6) == "checked: 6 digits, unit not in the EDS"
    assert check(entry(unit="N", factor=0.01), 0x00210000, 2) == "checked: N, 2 digits"
    raw = check(entry(unit="", factor=1.0), 0xFD000000, 3)
    assert raw == (
        "not checked (the EDS gives no cell unit): the node has "
        "unit dimensionless x 10^-3 (mV/V, mm/m), 3 digits"
    )


@pytest.mark.parametrize(
    ("unit", "digits", "e", "why"),
    [
        (
            0xFD000000,
            3,
            entry(),
            "the node has dimensionless x 10^-3 (mV/V, mm/m) (0xFD000000), 3 digits; "
            "the EDS has mV/V (0xFD000000), factor 1e-06 (6 digits)",
        ),
        (0xFA000000, 6, entry(), "the node has dimensionless x 10^-6 (uV/V, um/m) (0xFA000000)"),
        (0x03210000, NOT_REPORTED, entry(unit="N"), "the EDS has N (0x00210000)"),
        (NOT_REPORTED, 2, entry(factor=0.5), "factor 0.5 (not 10^-digits)"),
    ],
)
def test_check_refuses_a_difference_naming_both(unit, digits, e, why) -> None:
    with pytest.raises(ValueError, match=re.escape(why)):
        check(e, unit, digits)


# --- the master's check at start, against nodes served over an EDS on the virtual bus


def without_scaling(path: Path) -> Path:
    """A copy of rigs/amp404.eds without its 0x6131 and 0x6132 objects."""
    text = EDS.read_text()
    text = re.sub(r"\[613[12](sub\d+)?\]\n(?:[^\[\n][^\n]*\n|\n)*", "", text)
    text = text.replace("12=0x6131\n13=0x6132\n14=0x9130\n", "12=0x9130\n")
    text = text.replace("SupportedObjects=14\n", "SupportedObjects=12\n")
    path.write_text(text)
    return path


def served(cfg, eds: Path | None = None) -> dict[str, SimulatedNode]:
    """Both nodes of the rig served on its bus (over ``eds`` instead of the rig's)."""
    bus = cfg.bus("rig")
    return {
        n.name: SimulatedNode(n if eds is None else dataclasses.replace(n, eds=eds), open_bus(bus))
        for n in bus.canopen
    }


def close(nodes: dict[str, SimulatedNode]) -> None:
    for n in nodes.values():
        n.close()


def test_the_shipped_eds_declares_the_scaling_of_its_factor() -> None:
    import canopen

    node = canopen.LocalNode(1, str(EDS))
    for i in range(1, 7):
        assert node.sdo[0x6131][i].raw == unit_code("mV/V") == 0xFD000000
        assert node.sdo[0x6132][i].raw == digits_of(1e-6) == 6
        assert node.object_dictionary[0x9130][i].unit == "mV/V"


def nodes_health(cfg, eds: Path | None = None):
    """The CANopen nodes' health records once an acquisition started against served nodes."""
    nodes = served(cfg, eds)
    try:
        with Acquisition(cfg, arrival_hints=False) as acq:
            return acq.health.snapshot()["canopen"]
    finally:
        close(nodes)


def test_the_shipped_nodes_pass_and_their_record_says_checked(channel) -> None:
    h = nodes_health(on_channel(load_rig(RIG).can, "virtual", channel))
    assert h["AMP1"]["scaling"] == h["AMP2"]["scaling"] == "checked: mV/V, 6 digits"


@pytest.mark.parametrize(
    ("index", "sub", "value", "node_has"),
    [
        (0x6132, 3, 3, "dimensionless x 10^-3 (mV/V, mm/m) (0xFD000000), 3 digits"),
        (0x6131, 5, 0xFA000000, "dimensionless x 10^-6 (uV/V, um/m) (0xFA000000), 6 digits"),
        (0x6131, 1, 0x03210000, "kN (0x03210000), 6 digits"),
    ],
)
def test_a_node_whose_scaling_was_changed_is_refused_naming_it(
    channel, index, sub, value, node_has
) -> None:
    cfg = on_channel(load_rig(RIG).can, "virtual", channel)
    nodes = served(cfg)
    try:
        nodes["AMP2"].local.sdo[index][sub].raw = value  # the vendor's tool, before rigdaq
        with pytest.raises(BusError) as err:
            Acquisition(cfg).start()
        assert {n.state for n in nodes.values()} == {"PRE-OPERATIONAL"}  # none started
    finally:
        close(nodes)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(
        f"CANopen node AMP2 (id 2) on bus 'rig': input AI_Input_PV_{sub} (0x9130sub{sub}, its "
        f"scaling 0x6131sub{sub} and 0x6132sub{sub}): the node has {node_has}; "
        "amp404.eds has mV/V (0xFD000000), factor 1e-06 (6 digits)"
    ), text


def test_a_node_with_an_unknown_unit_code_is_refused_naming_the_code(channel) -> None:
    cfg = on_channel(load_rig(RIG).can, "virtual", channel)
    nodes = served(cfg)
    try:
        nodes["AMP1"].local.sdo[0x6131][2].raw = 0x00410300
        with pytest.raises(BusError, match=r"AMP1 .*AI_Input_PV_2 .*unit index 0x41 unknown"):
            Acquisition(cfg).start()
    finally:
        close(nodes)


def test_any_other_sdo_abort_is_a_named_bus_error(tmp_path, channel) -> None:
    cfg = on_channel(load_rig(RIG).can, "virtual", channel)
    wo = tmp_path / "wo.eds"  # the node's 0x6132sub2 write-only: it aborts the read 0x06010001
    block = "[6132sub2]\nParameterName=AI Decimal Digits PV 2\nObjectType=0x7\nDataType=0x0005\n"
    wo.write_text(
        EDS.read_text().replace(block + "AccessType=rw", block + "AccessType=wo"), "latin-1"
    )
    nodes = served(cfg, wo)
    try:
        with pytest.raises(BusError) as err:
            Acquisition(cfg).start()
    finally:
        close(nodes)
    assert str(err.value).startswith(
        "CANopen node AMP1 (id 1) on bus 'rig': SDO read of 0x6132sub2: Code 0x06010001"
    ), err.value


def test_a_node_that_does_not_report_its_scaling_is_accepted_and_recorded(
    tmp_path, channel
) -> None:
    cfg = on_channel(load_rig(RIG).can, "virtual", channel)
    h = nodes_health(cfg, without_scaling(tmp_path / "old.eds"))  # the EDS declares, the node not
    assert h["AMP1"]["scaling"] == "not reported by the node"


def test_an_eds_without_the_scaling_objects_records_not_in_the_eds(tmp_path, channel) -> None:
    eds = without_scaling(tmp_path / "bare.eds")
    rig = write_rig(tmp_path, **{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {eds}"})
    h = nodes_health(on_channel(rig.can, "virtual", channel))
    assert h["AMP1"]["scaling"] == h["AMP2"]["scaling"] == "not in the EDS"


SEQUENCE = "rigdaq: sequence/1\nname: short\nsteps:\n  - tare: {duration: 0.5 s}\n"
DIGITS_4 = (
    "[6132sub4]\nParameterName=AI Decimal Digits PV 4\nObjectType=0x7\nDataType=0x0005\n"
    "AccessType=rw\nDefaultValue="
)


def test_rigdaq_info_shows_the_check_and_an_inconsistent_eds_makes_run_exit_2(
    tmp_path, capsys
) -> None:
    from rigdaq.cli import main

    seq = tmp_path / "seq.yaml"
    seq.write_text(SEQUENCE)
    out = tmp_path / "rec"
    assert main(["run", str(seq), "--rig", str(RIG), "--virtual", "--out", str(out)]) == 0
    (run,) = [p for p in out.iterdir() if p.is_dir()]
    capsys.readouterr()
    assert main(["info", str(run)]) == 0
    text = capsys.readouterr().out
    for node in ("AMP1", "AMP2"):
        assert re.search(rf"\n  CANopen node {node}: .*, scaling checked: mV/V, 6 digits\n", text)
    # an EDS whose input 4 holds 3 decimal digits, its 0x9130 entry still Factor=0.000001:
    # the rig file is refused at load (before a node could be configured from it), one line
    # naming the file and both objects, exit 2, nothing recorded
    eds = tmp_path / "amp404.eds"
    assert DIGITS_4 + "6\n" in EDS.read_text()
    eds.write_text(EDS.read_text().replace(DIGITS_4 + "6\n", DIGITS_4 + "3\n"))
    (tmp_path / "rig.yaml").write_text(rig_text(**{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {eds}"}))
    argv = ["run", str(seq), "--rig", str(tmp_path / "rig.yaml"), "--virtual"]
    assert main([*argv, "--out", str(tmp_path / "refused")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"rigdaq run: error: {eds}: 0x6131sub4, 0x6132sub4: ")
    assert "got 'unit 0xFD000000, 3 digits'" in err[0]
    assert (
        "expected unit 0xFD000000 (mV/V), 6 digits: the Unit and Factor of AI_Input_PV_4"
        in (err[0])
    )
    assert not (tmp_path / "refused").exists()


def test_a_vendor_eds_without_unit_keys_is_refused_naming_the_eds_and_the_keys(tmp_path) -> None:
    """A vendor's EDS has no ``Unit``/``Factor`` keys: the channel is refused at load, naming
    the EDS and node (not the bus's DBC) and where the unit goes."""
    import re

    from rigdaq.config import load_rig

    eds = tmp_path / "vendor.eds"
    eds.write_text(re.sub(r"^(Unit|Factor)=.*\n", "", EDS.read_text(), flags=re.M))
    path = tmp_path / "rig.yaml"
    path.write_text(rig_text(**{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {eds}"}))
    with pytest.raises(ConfigError) as err:
        load_rig(path)
    text = str(err.value)
    assert "can.channels.L1.signal" in text and "of vendor.eds (CANopen node AMP1), unit ''" in text
    assert "in the EDS entry's Unit and Factor keys (Unit=mV/V, Factor=0.000001) or a scale" in text
