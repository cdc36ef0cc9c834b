"""DBC shapes public files have: a multiplexer that selects no signals, cp1252 text, and
cantools' refusals shown whole. Checked against cantools' own decoding and loading."""

from __future__ import annotations

from pathlib import Path

import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.canmodel import dbc as dbc_module
from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.dbc import load_dbc
from rigdaq.errors import ConfigError

from .dbc_check import check_against_cantools, message_block

# Motor_1 as opendbc's vw_pq.dbc has it: a multiplexer (M) and no multiplexed signal; NEST:
# a multiplexer selecting a second multiplexer that itself selects nothing.
MUX_NO_CHILDREN_DBC = """VERSION ""

NS_ :

BS_:

BU_: ECU

BO_ 291 Motor_1: 8 ECU
 SG_ sel M : 8|1@1+ (1,0) [0|1] "" ECU
 SG_ speed : 16|16@1+ (0.25,0) [0|16383] "rpm" ECU

BO_ 292 NEST: 8 ECU
 SG_ A M : 0|2@1+ (1,0) [0|3] "" ECU
 SG_ B m1M : 8|4@1+ (1,0) [0|15] "" ECU
 SG_ x m2 : 16|8@1- (0.5,-1) [0|0] "" ECU
 SG_ plain : 32|16@1+ (1,0) [0|0] "" ECU

"""


@pytest.fixture(scope="module")
def mux_db() -> cantools.database.can.Database:
    return cantools.database.load_string(MUX_NO_CHILDREN_DBC, database_format="dbc")


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_multiplexer_selecting_nothing_decodes_as_cantools_does(
    mux_db: cantools.database.can.Database, seed: int
) -> None:
    assert check_against_cantools(mux_db, np.random.default_rng(seed)) > 0


@settings(max_examples=100, deadline=None)
@given(frames=st.lists(st.binary(min_size=8, max_size=8), min_size=1, max_size=40))
def test_motor_1_frames_match_cantools_decode_message(
    mux_db: cantools.database.can.Database, frames: list[bytes]
) -> None:
    dec = BlockDecoder(mux_db)
    msg = mux_db.get_message_by_name("Motor_1")
    block = message_block(msg, np.frombuffer(b"".join(frames), np.uint8).reshape(-1, 8))
    rejected: dict[tuple[str, str], int] = {}
    (key, rows), *others = dec.split(block, rejected).items()
    assert key == "Motor_1" and not others and not rejected and rows.size == len(frames)
    ours = dec.decode_rows(key, block, rows)
    for i, frame in enumerate(frames):
        ref = mux_db.decode_message("Motor_1", frame, decode_choices=False)
        assert {k: float(v[i]) for k, v in ours.items()} == ref


def _cp1252_dbc(path: Path) -> Path:
    text = MUX_NO_CHILDREN_DBC.replace('"rpm"', '"°C"') + 'CM_ SG_ 291 speed "in µm/s";\n'
    path.write_bytes(text.encode("cp1252"))
    return path


def test_a_cp1252_dbc_loads_as_cantools_loads_it(tmp_path: Path) -> None:
    path = _cp1252_dbc(tmp_path / "cp1252.dbc")
    with pytest.raises(UnicodeDecodeError):
        path.read_bytes().decode("utf-8")
    ref = cantools.database.load_file(str(path))  # cantools' default for DBC: cp1252
    ours = load_dbc(path).get_message_by_name("Motor_1").get_signal_by_name("speed")
    want = ref.get_message_by_name("Motor_1").get_signal_by_name("speed")
    assert (ours.unit, ours.comment) == (want.unit, want.comment) == ("°C", "in µm/s")
    assert BlockDecoder(path).layouts["Motor_1"].signal("speed").unit == "°C"
    assert dbc_module.read_dbc_text(path) == path.read_bytes().decode("cp1252")


def test_utf8_is_read_first_and_undecodable_bytes_are_refused(tmp_path: Path) -> None:
    utf8 = tmp_path / "utf8.dbc"
    utf8.write_text(MUX_NO_CHILDREN_DBC.replace('"rpm"', '"°C"'), encoding="utf-8")
    sig = load_dbc(utf8).get_message_by_name("Motor_1").get_signal_by_name("speed")
    assert sig.unit == "°C"  # not 'Â°C', as cp1252 would read these bytes
    bad = tmp_path / "bad.dbc"
    bad.write_bytes(MUX_NO_CHILDREN_DBC.encode() + b'CM_ "\x81";\n')  # 0x81: not cp1252
    with pytest.raises(ConfigError, match=r"bad\.dbc: got 'byte \d+ \(0x81\)'.*UTF-8 or cp1252"):
        load_dbc(bad)


def test_cantools_refusal_reaches_the_line_whole(tmp_path: Path) -> None:
    name = "A_Rather_Long_Message_Name_As_Vendors_Write_Them_" + "X" * 30
    path = tmp_path / "overlap.dbc"
    path.write_text(
        MUX_NO_CHILDREN_DBC.replace(
            "BO_ 292 NEST",
            f"BO_ 293 {name}: 8 ECU\n"
            ' SG_ a : 0|8@1+ (1,0) [0|0] "" ECU\n'
            ' SG_ b : 4|8@1+ (1,0) [0|0] "" ECU\n\nBO_ 292 NEST',
        )
    )
    with pytest.raises(ConfigError) as exc:
        load_dbc(path)
    text = str(exc.value)
    assert name in text and "characters)" not in text and len(text.splitlines()) == 1


def test_a_syntax_error_quotes_only_a_window_of_the_file_line(tmp_path: Path) -> None:
    path = tmp_path / "syntax.dbc"
    path.write_text("[" * 20_000 + "\n" + MUX_NO_CHILDREN_DBC)
    with pytest.raises(ConfigError) as exc:
        load_dbc(path)
    text = str(exc.value)
    assert "Invalid syntax at line 1, column 1" in text and ">>!<<" in text
    assert len(text) < 400 and len(text.splitlines()) == 1
