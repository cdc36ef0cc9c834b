"""Block decoder and encoder against cantools, frame by frame, on random frames of every layout."""

from __future__ import annotations

import math
import os
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.canmodel.codec import REASON_TOO_LONG, BlockDecoder, load_dbc
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames
from rigdaq.errors import ConfigError, SignalError

from .conftest import DBC, FD_DBC
from .dbc_check import check_against_cantools

# Layouts the rig DBC does not use: big-endian signals of odd lengths, a short DLC, an extended
# id, full 64-bit signals, a 64-byte (CAN FD size) frame, offsets and non-unit scales.
ODD_DBC = """VERSION ""
BS_:
BU_: A
BO_ 291 BIG: 8 A
 SG_ be12 : 7|12@0- (0.5,-3) [-1030|1030] "" A
 SG_ be20 : 11|20@0+ (1,0) [0|1048575] "" A
 SG_ le5 : 43|5@1- (1,0) [-16|15] "" A
 SG_ be16 : 55|16@0+ (0.01,100) [100|755.35] "" A
BO_ 2164392500 EXT_SHORT: 3 A
 SG_ a : 0|7@1+ (1,0) [0|127] "" A
 SG_ b : 7|17@1- (2.5,1) [-163839|163841] "" A
BO_ 1092 FULL64: 8 A
 SG_ w : 0|64@1- (1,0) [0|0] "" A
BO_ 1093 BE64: 8 A
 SG_ w : 7|64@0+ (1,0) [0|0] "" A
BO_ 1094 LONG: 64 A
 SG_ z : 57|12@1+ (1,0) [0|0] "" A
 SG_ x : 300|20@1- (0.1,0) [0|0] "" A
 SG_ y : 503|13@0+ (1,0) [0|0] "" A
"""


@pytest.fixture(scope="module")
def rig_db() -> cantools.database.can.Database:
    return load_dbc(DBC)


@pytest.fixture(scope="module")
def odd_db() -> cantools.database.can.Database:
    return cantools.database.load_string(ODD_DBC, database_format="dbc")


def _check_against_cantools(db: cantools.database.can.Database, data: bytes, n: int) -> None:
    dec = BlockDecoder(db)
    for msg in db.messages:
        frames = np.frombuffer(data[: n * msg.length], np.uint8).reshape(n, msg.length)
        got = dec.decode_message(msg.name, frames)
        raw = dec.decode_message(msg.name, frames, scaling=False)
        for i, row in enumerate(frames):
            ref = msg.decode(row.tobytes(), decode_choices=False)
            ref_raw = msg.decode(row.tobytes(), decode_choices=False, scaling=False)
            for sig in msg.signals:
                assert got[sig.name][i] == ref[sig.name], (msg.name, sig.name, row.tobytes().hex())
                assert raw[sig.name][i] == ref_raw[sig.name]


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 20).flatmap(
        lambda n: st.tuples(st.just(n), st.binary(min_size=8 * n, max_size=8 * n))
    )
)
def test_rig_layouts_match_cantools(rig_db, nd) -> None:
    n, data = nd
    _check_against_cantools(rig_db, data, n)


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 20).flatmap(
        lambda n: st.tuples(st.just(n), st.binary(min_size=64 * n, max_size=64 * n))
    )
)
def test_odd_layouts_match_cantools(odd_db, nd) -> None:
    n, data = nd
    _check_against_cantools(odd_db, data, n)


def test_every_rig_message_compiled(rig_db) -> None:
    dec = BlockDecoder(DBC)
    names = {m.name for m in dec.layouts.values()}
    assert names == {m.name for m in rig_db.messages}
    assert dec.message("BRIDGE_R3").frame_id == 0x113


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_encoder_matches_cantools_encode(odd_db, rig_db, data) -> None:
    for db in (rig_db, odd_db):
        enc = BlockEncoder(db)
        for msg in db.messages:
            layout = enc.decoder.message(msg.name)
            raw = {
                s.name: data.draw(st.integers(s.raw_min, s.raw_max), label=f"{msg.name}.{s.name}")
                for s in layout.signals
            }
            ours = enc.encode(msg.name, raw, scaling=False)[0].tobytes()
            assert ours == msg.encode(raw, scaling=False, strict=False)
            # physical values as floats where float64 holds the raw value exactly
            phys = {
                k: v * sig.scale + sig.offset if sig.length <= 52 else v
                for (k, v), sig in zip(raw.items(), layout.signals, strict=True)
            }
            assert enc.encode(msg.name, phys)[0].tobytes() == msg.encode(phys, strict=False)


def test_encode_range_and_saturation() -> None:
    enc = BlockEncoder(DBC)
    with pytest.raises(SignalError, match="ch_a"):
        enc.encode("BRIDGE_F1", {"ch_a": 0.01})
    data = enc.encode("BRIDGE_F1", {"ch_a": [0.01, -0.01]}, saturate=True)
    back = enc.decoder.decode_message("BRIDGE_F1", data, scaling=False)["ch_a"]
    assert back.tolist() == [2**23 - 1, -(2**23)]
    with pytest.raises(KeyError, match="nope"):
        enc.encode("BRIDGE_F1", {"nope": 1})


def test_encode_frames_messages() -> None:
    enc = BlockEncoder(DBC)
    msgs = enc.encode_frames("ACTUATOR_FB", {"displacement": [0.01, -0.02], "counter": [1, 2]})
    assert [m.arbitration_id for m in msgs] == [0x80, 0x80]
    assert all(m.dlc == 8 and not m.is_extended_id for m in msgs)
    db = load_dbc(DBC)
    assert db.decode_message(0x80, msgs[1].data)["displacement"] == pytest.approx(-0.02)


def test_bad_dbc_file(tmp_path) -> None:
    with pytest.raises(ConfigError, match="readable"):
        load_dbc(tmp_path / "none.dbc")
    bad = tmp_path / "bad.dbc"
    bad.write_text("this is not a dbc")
    with pytest.raises(ConfigError):
        load_dbc(bad)


def test_frame_block_from_messages() -> None:
    msgs = [
        can.Message(timestamp=1.5, arbitration_id=0x101, data=b"\x01\x02", is_extended_id=False),
        can.Message(timestamp=2.0, arbitration_id=0x40, is_error_frame=True, data=bytes(8)),
    ]
    b = Frames.from_messages(msgs)
    assert len(b) == 2
    assert b.data[0].tolist() == [1, 2, 0, 0, 0, 0, 0, 0]
    assert b.dlc.tolist() == [2, 8]
    assert b.is_error.tolist() == [False, True]
    dec = BlockDecoder(DBC)
    assert dec.split(b) == {"BRIDGE_F1": [0]} or dec.split(b)["BRIDGE_F1"].tolist() == [0]
    joined = Frames.concatenate([b, b.take(np.array([1]))])
    assert joined.id.tolist() == [0x101, 0x40, 0x40]


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 30), st.integers(8, 64), st.randoms(use_true_random=False))
def test_decode_rows_into_matches_decode_rows(odd_db, rig_db, n, width, rnd) -> None:
    """Signals written in place are decode_rows' values as float64 (8-byte and wider blocks)."""
    rng = np.random.default_rng(rnd.randint(0, 2**32))
    for db in (odd_db, rig_db):
        dec = BlockDecoder(db)
        block = Frames.from_arrays(
            np.zeros(n, np.int64),
            np.zeros(n, np.uint32),
            8,
            rng.integers(0, 256, (n, width), dtype=np.uint8),
        )
        rows = np.flatnonzero(rng.random(n) < 0.7)
        for msg in db.messages:
            ref = dec.decode_rows(msg.name, block, rows)
            into = {s.name: np.empty(rows.size) for s in msg.signals[::2]}
            rest = dec.decode_rows_into(msg.name, block, rows, into)
            assert set(rest) | set(into) == set(ref) and not set(rest) & set(into)
            for name, v in into.items():
                np.testing.assert_array_equal(v, ref[name].astype(np.float64))
            for name, v in rest.items():
                assert v.dtype == ref[name].dtype
                np.testing.assert_array_equal(v, ref[name])


# Multiplexing (simple, extended with nested and multi-valued multiplexers), IEEE floats of both
# byte orders, two messages of one name, a standard and an extended message of one numeric id,
# and a message the block decoder cannot compile (a 64-bit signal not byte-aligned).
MUX_DBC = """VERSION ""
BS_:
BU_: AMP B
BO_ 512 AMP_MUX: 8 AMP
 SG_ page M : 0|4@1+ (1,0) [0|15] "" B
 SG_ ch_1 m0 : 8|24@1- (1e-9,0) [0|0] "V/V" B
 SG_ ch_2 m0 : 32|24@1- (1e-9,0) [0|0] "V/V" B
 SG_ ch_3 m1 : 8|24@1- (1e-9,0) [0|0] "V/V" B
 SG_ temp m1 : 39|16@0- (0.01,20) [0|0] "degC" B
 SG_ status : 56|8@1+ (1,0) [0|255] "" B
BO_ 2147484160 EXT_MUX: 8 AMP
 SG_ MUX_A M : 0|8@1+ (1,0) [0|0] "" B
 SG_ a_1 m1 : 8|8@1- (1,0) [0|0] "" B
 SG_ MUX_B m2M : 8|8@1+ (1,0) [0|0] "" B
 SG_ b_0 m0 : 16|16@1- (0.5,0) [0|0] "" B
 SG_ b_many m1 : 16|16@0+ (1,-100) [0|0] "" B
BO_ 768 FLOATS: 8 AMP
 SG_ f_le : 0|32@1- (1,0) [0|0] "N" B
 SG_ f_be : 39|32@0- (2,1) [0|0] "kN" B
BO_ 769 DOUBLE: 8 AMP
 SG_ d : 7|64@0- (1,0) [0|0] "m/m" B
BO_ 1024 TWIN: 8 AMP
 SG_ x : 0|16@1- (1,0) [0|0] "" B
BO_ 1025 TWIN: 8 AMP
 SG_ x : 0|16@0- (1,0) [0|0] "" B
BO_ 291 SAME_ID_STD: 4 AMP
 SG_ v : 0|32@1+ (1,0) [0|0] "" B
BO_ 2147483939 SAME_ID_EXT: 4 AMP
 SG_ w : 0|32@1- (1,0) [0|0] "" B
BO_ 770 WIDE: 16 AMP
 SG_ odd : 4|64@1+ (1,0) [0|0] "" B
SIG_VALTYPE_ 768 f_le : 1;
SIG_VALTYPE_ 768 f_be : 1;
SIG_VALTYPE_ 769 d : 2;
SG_MUL_VAL_ 2147484160 a_1 MUX_A 1-1;
SG_MUL_VAL_ 2147484160 MUX_B MUX_A 2-2;
SG_MUL_VAL_ 2147484160 b_0 MUX_B 0-0;
SG_MUL_VAL_ 2147484160 b_many MUX_B 1-3, 7-7;
"""


@pytest.fixture(scope="module")
def mux_db() -> cantools.database.can.Database:
    return cantools.database.load_string(MUX_DBC, database_format="dbc")


@settings(max_examples=40, deadline=None)
@given(st.randoms(use_true_random=False))
def test_mux_float_and_duplicate_layouts_match_cantools(mux_db, rnd) -> None:
    rng = np.random.default_rng(rnd.randint(0, 2**32))
    assert check_against_cantools(mux_db, rng) > 0


@settings(max_examples=20, deadline=None)
@given(st.randoms(use_true_random=False))
def test_float_values_round_trip_through_the_encoder(mux_db, rnd) -> None:
    """Floats encode to the IEEE bits cantools writes and decode back, NaN and inf included."""
    rng = np.random.default_rng(rnd.randint(0, 2**32))
    enc = BlockEncoder(mux_db)
    f = np.concatenate([rng.normal(0, 1e3, 6).astype(np.float32), [np.nan, np.inf, -0.0]])
    data = enc.encode("FLOATS", {"f_le": f, "f_be": 2 * f.astype(np.float64) + 1})
    msg = mux_db.get_message_by_name("FLOATS")
    for row, v in zip(data, f.tolist(), strict=True):
        ref = msg.decode(row.tobytes())
        assert (math.isnan(v) and math.isnan(ref["f_le"])) or ref["f_le"] == v
    back = enc.decoder.decode_message("FLOATS", data)["f_le"]
    np.testing.assert_array_equal(back, f.astype(np.float64))


def test_messages_keyed_by_id_and_extended(mux_db) -> None:
    dec = BlockDecoder(mux_db)
    assert dec.resolve("TWIN@0x400").frame_id == 0x400
    assert dec.resolve("0x401").key == "TWIN@0x401"
    with pytest.raises(ConfigError, match="TWIN@0x400, TWIN@0x401"):
        dec.resolve("TWIN")
    assert dec.resolve("0x123").key == "SAME_ID_STD"
    assert dec.resolve("0x00000123").key == "SAME_ID_EXT"
    assert dec.resolve("AMP.FLOATS").key == "FLOATS"  # NODE.NAME: the sender's message
    # both twins' frames are split to their own id, none lost or decoded with the other layout
    block = Frames.from_messages(
        [
            can.Message(arbitration_id=0x400, is_extended_id=False, data=b"\x01\x02" + bytes(6)),
            can.Message(arbitration_id=0x401, is_extended_id=False, data=b"\x01\x02" + bytes(6)),
            can.Message(arbitration_id=0x123, is_extended_id=True, data=bytes(4)),
            can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(4)),
        ]
    )
    split = dec.split(block)
    assert {k: v.tolist() for k, v in split.items()} == {
        "TWIN@0x400": [0],
        "TWIN@0x401": [1],
        "SAME_ID_EXT": [2],
        "SAME_ID_STD": [3],
    }
    assert dec.decode_rows("TWIN@0x400", block, split["TWIN@0x400"])["x"].tolist() == [0x201]
    other = mux_db.get_message_by_frame_id(0x401).decode(b"\x01\x02" + bytes(6))["x"]
    assert dec.decode_rows("TWIN@0x401", block, split["TWIN@0x401"])["x"].tolist() == [other]
    assert other != 0x201


def test_multiplexed_signal_sets_resolved_by_signal(mux_db) -> None:
    dec = BlockDecoder(mux_db)
    assert dec.resolve("AMP_MUX", "ch_3").key == "AMP_MUX[page=1]"
    assert dec.resolve("AMP_MUX[page=0]").selector == (("page", 0),)
    assert dec.resolve("EXT_MUX", "b_0").key == "EXT_MUX[MUX_A=2,MUX_B=0]"
    with pytest.raises(ConfigError, match=r"EXT_MUX\[MUX_A=2,MUX_B=1\], .*MUX_B=7\]"):
        dec.resolve("EXT_MUX", "b_many")  # one signal in four sets: the set must be named
    assert dec.resolve("EXT_MUX[MUX_A=2,MUX_B=7]").signal("b_many").offset == -100
    with pytest.raises(ConfigError, match="status"):
        dec.resolve("AMP_MUX", "status")  # in every signal set: the set must be named
    with pytest.raises(ConfigError, match="nope"):
        dec.resolve("AMP_MUX", "nope")


def test_undecodable_message_refused_only_when_used(mux_db) -> None:
    """A message rigdaq cannot compile leaves the rest of the DBC usable; naming it gives the
    reason, and its frames are counted, never decoded."""
    dec = BlockDecoder(mux_db)
    assert "odd" in dec.compiled.unsupported["WIDE"]
    with pytest.raises(ConfigError, match=r"WIDE.*spans more than 8 bytes"):
        dec.resolve("WIDE")
    block = Frames.from_messages(
        [can.Message(arbitration_id=770, is_extended_id=False, is_fd=True, data=bytes(16))], 64
    )
    rejected: dict[tuple[str, str], int] = {}
    assert dec.split(block, rejected) == {}
    assert rejected == {("WIDE", dec.compiled.unsupported["WIDE"]): 1}


def test_fd_frame_on_a_classic_bus_counted_never_decoded() -> None:
    """A 64-byte frame on a classic bus is kept whole (for the recording) and counted by a
    decoder given the bus's width, never decoded."""
    dec = BlockDecoder(FD_DBC)
    data = bytes(range(64))
    msg = can.Message(arbitration_id=0x110, is_extended_id=False, is_fd=True, data=data)
    block = Frames.from_messages([msg], width=8)
    assert block.width == 64 and block.data[0].tobytes() == data and block.dlc.tolist() == [64]
    rejected: dict[tuple[str, str], int] = {}
    assert dec.split(block, rejected, max_length=8) == {}
    assert rejected == {("BRIDGE_FD", REASON_TOO_LONG): 1}
    assert list(dec.split(block)) == ["BRIDGE_FD"]  # on an FD bus (the block's width) it is


def test_public_dbc_files_match_cantools() -> None:
    """Every decodable signal of the DBC files in $RIGDAQ_DBC_DIR (e.g. commaai/opendbc's
    ``opendbc/dbc`` and cantools' ``tests/files/dbc``; not shipped) agrees with cantools."""
    folder = os.environ.get("RIGDAQ_DBC_DIR")
    if not folder:
        pytest.skip("set RIGDAQ_DBC_DIR to a folder of DBC files")
    rng = np.random.default_rng(0)
    compared = 0
    for path in sorted(Path(folder).glob("**/*.dbc")):
        try:
            db = load_dbc(path)
        except ConfigError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc)
            continue
        compared += check_against_cantools(db, rng)
    assert compared > 0


def test_bad_dbc_is_one_line_with_cantools_whole_text(tmp_path) -> None:
    bad = tmp_path / "overlap.dbc"
    bad.write_text(
        'VERSION ""\nBS_:\nBU_: A\nBO_ 1 M: 8 A\n SG_ a : 0|16@1+ (1,0) [0|0] "" A\n'
        ' SG_ b : 8|16@1+ (1,0) [0|0] "" A\n'
    )
    with pytest.raises(ConfigError) as info:
        load_dbc(bad)
    text = str(info.value)
    assert "\n" not in text and str(bad) in text and "overlapping" in text
    syntax = tmp_path / "syntax.dbc"
    syntax.write_text('VERSION ""\nBO_ 1 M: 8 A\n SG_ 0bad : 0|16@1+ (1,0) [0|0] "" A\n')
    with pytest.raises(ConfigError, match="Invalid syntax at line 3"):
        load_dbc(syntax)
