"""Fixed-width frame JSON: exact round trip, valid JSON, fallback parser."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.canmodel.frames import FLAG_NAMES, Frames
from rigdaq.errors import RecordingError
from rigdaq.record.canjson import FRAME_SCHEMA, decode_frames, encode_frames, frame_record_length


@st.composite
def frame_blocks(draw: st.DrawFn) -> Frames:
    width = draw(st.sampled_from([8, 64]))
    n = draw(st.integers(0, 40))
    t = draw(st.lists(st.integers(0, 2**63 - 1), min_size=n, max_size=n))
    ids = draw(st.lists(st.integers(0, 2**32 - 1), min_size=n, max_size=n))
    flags = draw(st.lists(st.integers(0, 63), min_size=n, max_size=n))
    dlc = draw(st.lists(st.integers(0, width), min_size=n, max_size=n))
    data = np.zeros((n, width), np.uint8)
    for i, m in enumerate(dlc):
        data[i, :m] = draw(st.lists(st.integers(0, 255), min_size=m, max_size=m))
    return Frames(
        np.array(t, np.int64),
        np.array(ids, np.uint32),
        np.array(flags, np.uint8),
        np.array(dlc, np.uint8),
        data,
    )


def _same(a: Frames, b: Frames) -> None:
    for f in ("t_ns", "id", "flags", "dlc", "data"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


@settings(max_examples=150, deadline=None)
@given(frame_blocks())
def test_round_trip_is_exact(frames: Frames) -> None:
    rows = encode_frames(frames)
    assert rows.shape == (len(frames), frame_record_length(frames.width))
    _same(decode_frames(rows), frames)


@settings(max_examples=60, deadline=None)
@given(frame_blocks())
def test_every_row_is_json_with_the_schema_fields(frames: Frames) -> None:
    rows = encode_frames(frames)
    for i, row in enumerate(rows):
        obj = json.loads(row.tobytes())
        assert set(obj) == set(FRAME_SCHEMA["required"])
        t = obj["timestamp"]["sec"] * 10**9 + obj["timestamp"]["nsec"]
        assert t == frames.t_ns[i]
        assert obj["id"] == frames.id[i]
        assert obj["dlc"] == frames.dlc[i] == len(obj["data"])
        assert obj["data"] == frames.data[i, : frames.dlc[i]].tolist()
        for name, bit in FLAG_NAMES:
            assert obj[name] == bool(frames.flags[i] & bit)
    if len(frames) and frames.width == 8:
        _same(decode_frames([r.tobytes() for r in rows]), frames)


def test_edited_payload_falls_back_to_json() -> None:
    f = Frames(
        np.array([5], np.int64),
        np.array([0x101], np.uint32),
        np.array([1], np.uint8),
        np.array([2], np.uint8),
        np.array([[7, 9, 0, 0, 0, 0, 0, 0]], np.uint8),
    )
    compact = json.dumps(json.loads(encode_frames(f)[0].tobytes())).encode()
    _same(decode_frames([compact]), f)


def test_not_a_frame_is_refused() -> None:
    with pytest.raises(RecordingError):
        decode_frames([b'{"hello": 1}'])
    with pytest.raises(RecordingError):
        encode_frames(
            Frames(
                np.array([-1], np.int64),
                np.zeros(1, np.uint32),
                np.zeros(1, np.uint8),
                np.zeros(1, np.uint8),
                np.zeros((1, 8), np.uint8),
            )
        )
