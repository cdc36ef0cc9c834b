"""Block decoder and encoder against cantools, frame by frame, on random frames of every layout."""

from __future__ import annotations

import can
import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.bus.codec import BlockDecoder, BlockEncoder, FrameBlock, load_dbc
from rigdaq.errors import ConfigError, SignalError

from .conftest import DBC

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


def test_float_signal_refused() -> None:
    text = (
        'VERSION ""\nBS_:\nBU_: A\nBO_ 1 F: 4 A\n SG_ f : 0|32@1- (1,0) [0|0] "" A\n'
        "SIG_VALTYPE_ 1 f : 1;\n"
    )
    db = cantools.database.load_string(text, database_format="dbc")
    with pytest.raises(ConfigError, match="float"):
        BlockDecoder(db)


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
    b = FrameBlock.from_messages(msgs)
    assert len(b) == 2
    assert b.data[0].tolist() == [1, 2, 0, 0, 0, 0, 0, 0]
    assert b.dlc.tolist() == [2, 8]
    assert b.is_error.tolist() == [False, True]
    dec = BlockDecoder(DBC)
    assert dec.split(b) == {"BRIDGE_F1": [0]} or dec.split(b)["BRIDGE_F1"].tolist() == [0]
    joined = FrameBlock.concatenate([b, b.take(np.array([1]))])
    assert joined.arbitration_id.tolist() == [0x101, 0x40, 0x40]


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 30), st.integers(8, 64), st.randoms(use_true_random=False))
def test_decode_rows_into_matches_decode_rows(odd_db, rig_db, n, width, rnd) -> None:
    """Signals written in place are decode_rows' values as float64 (8-byte and wider blocks)."""
    rng = np.random.default_rng(rnd.randint(0, 2**32))
    for db in (odd_db, rig_db):
        dec = BlockDecoder(db)
        block = FrameBlock(
            timestamp=np.zeros(n),
            arbitration_id=np.zeros(n, np.uint32),
            dlc=np.full(n, 8, np.uint8),
            data=rng.integers(0, 256, (n, width), dtype=np.uint8),
            is_error=np.zeros(n, bool),
            is_extended=np.zeros(n, bool),
            is_remote=np.zeros(n, bool),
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
