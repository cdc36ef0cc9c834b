"""The CAN section against any DBC: messages named by name, key or id; per-message counters;
undecodable messages refused only when used; a malformed DBC is one line and exit 2."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from rigdaq.bus.pipeline import converter_for
from rigdaq.cli import main
from rigdaq.config import load_rig
from rigdaq.errors import ConfigError
from rigdaq.loadcell.units import CellInput

ROOT = Path(__file__).resolve().parents[2]

# rigdaq.dbc plus: a second message named BRIDGE_F1 (another id), a message rigdaq cannot
# compile, and a copy of BRIDGE_R3 whose counter is ``seq`` (16 bits)
EXTRA = """
BO_ 1280 BRIDGE_F1: 8 AMP_FRONT
 SG_ ch_a : 0|24@1- (1e-09,0) [0|0] "V/V" RIGDAQ
 SG_ counter : 48|12@1+ (1,0) [0|4095] "" RIGDAQ
BO_ 1281 WIDE: 16 AMP_FRONT
 SG_ odd : 4|64@1+ (1,0) [0|0] "" RIGDAQ
BO_ 1282 BRIDGE_SEQ: 8 AMP_REAR
 SG_ ch_a : 0|24@1- (1e-09,0) [0|0] "V/V" RIGDAQ
 SG_ ch_b : 24|24@1- (1e-09,0) [0|0] "V/V" RIGDAQ
 SG_ seq : 48|16@1+ (1,0) [0|65535] "" RIGDAQ
"""


@pytest.fixture
def lab(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "rigs", tmp_path / "rigs")
    shutil.copytree(ROOT / "calibration", tmp_path / "calibration")
    dbc = tmp_path / "rigs" / "rigdaq.dbc"
    dbc.write_text(dbc.read_text() + EXTRA)
    return tmp_path / "rigs" / "multileaf-spring-only.yaml"


def edit(path: Path, change) -> Path:
    data = yaml.safe_load(path.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def refused(path: Path, *fragments: str) -> str:
    with pytest.raises(ConfigError) as err:
        load_rig(path)
    msg = str(err.value)
    assert "\n" not in msg
    for f in fragments:
        assert f in msg, msg
    return msg


def _channels(d: dict, **changes: dict) -> None:
    for name, change in changes.items():
        d["can"]["channels"][name].update(change)


def test_unused_undecodable_message_leaves_the_rig_usable(lab: Path) -> None:
    """WIDE cannot be decoded in blocks and BRIDGE_F1 is now ambiguous: every channel by name
    then fails for BRIDGE_F1 only, and naming it by key or id loads."""
    refused(lab, "can.channels.L1.message", "BRIDGE_F1@0x101, BRIDGE_F1@0x500")
    rig = edit(
        lab,
        lambda d: _channels(d, L1={"message": "BRIDGE_F1@0x101"}, L2={"message": "0x101"}),
    )
    can_cfg = load_rig(rig).can
    dec = can_cfg.bus("rig").codec()
    assert dec is can_cfg.bus("rig").decoder  # compiled once, carried in the configuration
    assert dec.resolve(can_cfg.channel("L2").message).key == "BRIDGE_F1@0x101"
    assert "WIDE" in dec.compiled.unsupported


def test_used_undecodable_message_refused_with_the_reason(lab: Path) -> None:
    rig = edit(
        lab,
        lambda d: _channels(
            d,
            L1={"message": "BRIDGE_F1@0x101"},
            L2={"message": "WIDE", "signal": "odd"},
        ),
    )
    refused(rig, "can.channels.L2.message", "WIDE", "spans more than 8 bytes")


def test_counter_named_per_message(lab: Path) -> None:
    from rigdaq.bus.samples import SampleDecoder

    def change(d: dict) -> None:
        _channels(
            d,
            L1={"message": "BRIDGE_F1@0x101"},
            L2={"message": "BRIDGE_F1@0x101"},
            L12={"message": "BRIDGE_SEQ"},
            L13={"message": "BRIDGE_SEQ"},
        )
        d["can"]["buses"]["rig"]["framing"] = {"BRIDGE_SEQ": {"counter": "seq"}}

    rig = load_rig(edit(lab, change))
    assert rig.can.bus("rig").counters == (("BRIDGE_SEQ", "seq"),)
    dec = SampleDecoder(rig.can)
    bits = dict(zip((m.key for m in dec.aligner.members), dec.aligner.member_bits, strict=True))
    assert bits["rig/BRIDGE_SEQ"] == 16 and bits["rig/BRIDGE_R1"] == 12


def test_framing_counter_must_exist(lab: Path) -> None:
    def change(d: dict) -> None:
        _channels(d, L1={"message": "0x101"}, L2={"message": "0x101"})
        d["can"]["buses"]["rig"]["framing"] = {"BRIDGE_R1": {"counter": "seq"}}

    refused(edit(lab, change), "can.buses.rig.framing.BRIDGE_R1.signal", "seq")


def test_malformed_dbc_is_one_line_and_exit_2(lab: Path, capsys) -> None:
    (lab.parent / "rigdaq.dbc").write_text(
        'VERSION ""\nBO_ 1 M: 8 A\n SG_ 0x : 0|8@1+ (1,0) [0|0] "" A\n'
    )
    assert main(["check", str(lab)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rigdaq.dbc" in err and "Invalid syntax at line 3" in err


UNITS_DBC = """
BO_ 1283 AMP_UNITS: 8 AMP_REAR
 SG_ mv : 0|16@1- (0.0001,0) [0|0] "mV/V" RIGDAQ
 SG_ ue : 16|16@1- (1,0) [0|0] "ue" RIGDAQ
 SG_ kn : 32|8@1- (0.5,0) [0|0] "kN" RIGDAQ
 SG_ raw : 40|8@1- (1,0) [0|0] "" RIGDAQ
 SG_ counter : 48|12@1+ (1,0) [0|4095] "" RIGDAQ
 SG_ temp : 60|4@1+ (1,0) [0|15] "degC" RIGDAQ
BO_ 1284 ACT_MM: 8 ACTUATOR
 SG_ displacement : 0|24@1- (0.001,0) [0|0] "mm" RIGDAQ
 SG_ counter : 48|12@1+ (1,0) [0|4095] "" RIGDAQ
"""


@pytest.fixture
def unit_lab(lab: Path) -> Path:
    dbc = lab.parent / "rigdaq.dbc"
    dbc.write_text(dbc.read_text().replace(EXTRA, "") + UNITS_DBC)
    return lab


def test_cell_units_taken_from_the_dbc(unit_lab: Path) -> None:
    scale = {"digits": [0, 100], "value": ["0 mV/V", "0.2 mV/V"]}
    rig = load_rig(
        edit(
            unit_lab,
            lambda d: _channels(
                d,
                L9={"message": "AMP_UNITS", "signal": "mv"},
                L10={"message": "AMP_UNITS", "signal": "ue"},
                L12={"message": "AMP_UNITS", "signal": "kn"},
                L13={"message": "AMP_UNITS", "signal": "raw", "scale": scale},
            ),
        )
    )
    inputs = {c: rig.can.channel(c).input for c in ("L1", "L9", "L10", "L12", "L13")}
    assert inputs["L1"] == CellInput("ratio", 1.0)
    assert inputs["L9"] == CellInput("ratio", 1e-3)
    assert inputs["L10"] == CellInput("strain", 1e-6)
    assert inputs["L12"] == CellInput("force", 1e3)
    assert inputs["L13"].quantity == "ratio"
    assert inputs["L13"].gain == pytest.approx(2e-6) and inputs["L13"].offset == 0
    assert converter_for(rig).inputs[-1] == inputs["L13"]


def test_unknown_or_mismatched_unit_refused(unit_lab: Path) -> None:
    rig = edit(unit_lab, lambda d: _channels(d, L9={"message": "AMP_UNITS", "signal": "temp"}))
    refused(rig, "can.channels.L9.signal", "AMP_UNITS.temp", "rigdaq.dbc", "'degC'", "mV/V")
    scale = {"digits": [0, 100], "value": ["0 mV/V", "2 N"]}
    rig = edit(
        unit_lab,
        lambda d: _channels(d, L9={"message": "AMP_UNITS", "signal": "raw", "scale": scale}),
    )
    refused(rig, "can.channels.L9.scale.value", "one quantity")
    scale = {"digits": [0, 100], "value": ["0 mV/V", "2 mV/V"]}
    rig = edit(
        unit_lab,
        lambda d: _channels(d, L9={"message": "AMP_UNITS", "signal": "mv", "scale": scale}),
    )
    refused(rig, "can.channels.L9.signal", "'mV/V'", "digits")

    def act_mm(d: dict) -> None:
        d["can"]["channels"]["L9"] = {"bus": "rig", "message": "BRIDGE_R2", "signal": "ch_a"}
        _channels(d, displacement={"message": "ACT_MM"})

    rig = edit(unit_lab, act_mm)
    refused(rig, "can.channels.displacement.signal", "'mm'", "unit 'm'")


def test_sync_and_time_framing_parsed_and_never_mixed(lab: Path) -> None:
    from rigdaq.bus.samples import SampleDecoder

    def change(d: dict) -> None:
        _channels(d, L1={"message": "0x101"}, L2={"message": "0x101"})
        d["can"]["buses"]["rig"]["framing"] = {
            "BRIDGE_R1": "time",
            "BRIDGE_R2": {"sync": "SETPOINT"},
        }
        d["can"]["buses"]["rig"]["produce_sync"] = "SETPOINT"

    rig = load_rig(edit(lab, change))
    bus = rig.can.bus("rig")
    assert bus.timed == ("BRIDGE_R1",) and bus.syncs == (("BRIDGE_R2", "SETPOINT"),)
    assert bus.produce_sync == "SETPOINT"
    assert bus.framing("BRIDGE_R2") == ("sync", "SETPOINT")
    assert bus.framing("BRIDGE_R3") == ("counter", "counter")
    with pytest.raises(ConfigError, match="one framing for every device"):
        SampleDecoder(rig.can)

    def bad(d: dict) -> None:
        d["can"]["buses"]["rig"]["framing"] = {"BRIDGE_R1": "timed"}
        del d["can"]["buses"]["rig"]["produce_sync"]

    refused(edit(lab, bad), "can.buses.rig.framing.BRIDGE_R1", "{sync: MESSAGE}")
