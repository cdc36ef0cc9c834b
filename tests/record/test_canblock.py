"""Frame blocks (protobuf ``rigdaq.CanFrameBlock``): exact round trip, decodable by the protobuf
package from the embedded descriptor, splitting, refusals; and old JSON recordings still read
and recover."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.canmodel.frames import Frames
from rigdaq.errors import RecordingError
from rigdaq.record import canblock
from rigdaq.record.canjson import FRAME_SCHEMA, encode_frames
from rigdaq.record.mcap_file import McapFile
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.recover import recover_mcap


@st.composite
def frame_blocks(draw: st.DrawFn) -> Frames:
    width = draw(st.sampled_from([8, 64]))
    n = draw(st.integers(1, 60))
    t0 = draw(st.integers(0, 2**62))
    dt = draw(st.lists(st.integers(0, 2**32 - 1), min_size=n, max_size=n))
    dlc = np.array(draw(st.lists(st.integers(0, width), min_size=n, max_size=n)), np.uint8)
    data = np.array(
        draw(st.lists(st.integers(0, 255), min_size=n * width, max_size=n * width)), np.uint8
    ).reshape(n, width)
    data[np.arange(width)[None, :] >= dlc[:, None]] = 0
    return Frames(
        t0 + np.array(dt, np.int64),
        np.array(draw(st.lists(st.integers(0, 2**32 - 1), min_size=n, max_size=n)), np.uint32),
        np.array(draw(st.lists(st.integers(0, 63), min_size=n, max_size=n)), np.uint8),
        dlc,
        data,
    )


def _same(a: Frames, b: Frames) -> None:
    for f in ("t_ns", "id", "flags", "dlc", "data"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def protobuf_class() -> type:
    fds = descriptor_pb2.FileDescriptorSet.FromString(canblock.file_descriptor_set())
    pool = descriptor_pool.DescriptorPool()
    for file in fds.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(canblock.SCHEMA_NAME))


@settings(max_examples=150, deadline=None)
@given(frame_blocks())
def test_round_trip_is_exact(frames: Frames) -> None:
    payload = canblock.encode_block(frames)
    _same(canblock.decode_block(payload), frames)
    assert canblock.block_frame_count(payload) == len(frames)


@settings(max_examples=60, deadline=None)
@given(frame_blocks())
def test_the_protobuf_package_reads_what_the_descriptor_says(frames: Frames) -> None:
    msg = protobuf_class().FromString(canblock.encode_block(frames))
    n = len(frames)
    assert [msg.t0_ns + d for d in msg.dt_ns] == frames.t_ns.tolist()
    assert list(msg.id) == frames.id.tolist() and msg.width == frames.width
    assert list(msg.flags) == frames.flags.tolist() and list(msg.dlc) == frames.dlc.tolist()
    planes = np.frombuffer(msg.data, np.uint8).reshape(frames.width, n)
    np.testing.assert_array_equal(planes.T, frames.data)
    # and what protobuf writes (fields in its own order and packing) decodes the same
    _same(canblock.decode_block(msg.SerializeToString()), frames)


def test_split_blocks_bounds_size_and_span() -> None:
    n = canblock.MAX_FRAMES * 2 + 5
    t = 1_765_674_123_000_000_000 + np.arange(n, dtype=np.int64) * 1_000_000  # 1 ms apart
    t[-3:] += 10 * 10**9  # a 10 s pause
    frames = Frames(
        t, np.zeros(n, np.uint32), np.zeros(n, np.uint8), np.zeros(n, np.uint8),
        np.zeros((n, 8), np.uint8),
    )  # fmt: skip
    blocks = list(canblock.split_blocks(frames))
    assert sum(len(b) for b in blocks) == n
    assert max(len(b) for b in blocks) <= canblock.MAX_FRAMES
    assert all(int(b.t_ns.max() - b.t_ns.min()) < 2**32 for b in blocks)
    _same(Frames.concatenate(blocks), frames)


@pytest.mark.parametrize(
    "payload",
    [b"\x0a", b"\x12\x05abc", b"\x0f", b"\x12\x04\x00\x00\x00\x00\x30\x09"],
    ids=["truncated-length", "truncated-field", "bad-wire-type", "bad-width"],
)
def test_a_malformed_block_is_a_recording_error(payload: bytes) -> None:
    with pytest.raises(RecordingError, match="not a CanFrameBlock"):
        canblock.decode_block(payload)


def _old_json_recording(path: Path, frames: Frames, per_chunk: int) -> None:
    """A recording as rigdaq wrote it before the block encoding: one JSON message per frame."""
    with path.open("xb", buffering=0) as f:
        out = McapFile(f, chunk_size=1 << 30)
        out.start()
        sid = out.register_schema("rigdaq.CanFrame", FRAME_SCHEMA)
        cid = out.register_channel("/can/rig/rx", sid, {"bus": "rig", "direction": "rx"})
        for lo in range(0, len(frames), per_chunk):
            part = frames.take(slice(lo, lo + per_chunk))
            out.add_messages(cid, part.t_ns, encode_frames(part))
            out.flush()
        out.finish()


def _frames(n: int) -> Frames:
    rng = np.random.default_rng(7)
    return Frames(
        1_765_674_123_000_000_000 + np.cumsum(rng.integers(1, 10**5, n)).astype(np.int64),
        rng.integers(0, 0x800, n).astype(np.uint32),
        np.zeros(n, np.uint8),
        np.full(n, 8, np.uint8),
        rng.integers(0, 256, (n, 8)).astype(np.uint8),
    )


def test_an_old_json_recording_still_reads_and_recovers(tmp_path: Path) -> None:
    frames = _frames(3000)
    old = tmp_path / "old.mcap"
    _old_json_recording(old, frames, per_chunk=1000)
    runs = list(McapRunReader(old).frame_runs())
    _same(Frames.concatenate(r.frames for r in runs), frames)
    np.testing.assert_array_equal(np.concatenate([r.sequence for r in runs]), np.arange(3000))
    crashed = tmp_path / "crashed.mcap"
    crashed.write_bytes(old.read_bytes()[: old.stat().st_size * 3 // 4])  # a torn last chunk
    report = recover_mcap(crashed, tmp_path / "recovered.mcap")
    assert report.frames == {"/can/rig/rx": 2000} and report.contiguous


def test_recovery_counts_frames_in_blocks_and_finds_a_lost_block(tmp_path: Path) -> None:
    frames = _frames(3000)
    path = tmp_path / "blocks.mcap"
    with path.open("xb", buffering=0) as f:
        out = McapFile(f)
        out.start()
        sid = out.register_schema(
            canblock.SCHEMA_NAME, canblock.file_descriptor_set(), canblock.SCHEMA_ENCODING
        )
        cid = out.register_channel("/can/rig/rx", sid, {}, canblock.MESSAGE_ENCODING)
        for lo in (0, 1000, 2500):  # frames [2000, 2500) never written: a lost block
            part = frames.take(slice(lo, lo + 500 if lo == 2500 else lo + 1000))
            payload = np.frombuffer(canblock.encode_block(part), np.uint8)[None, :]
            out.add_messages(cid, part.t_ns[:1], payload, np.array([lo]))
        out.finish()
    report = recover_mcap(path, tmp_path / "recovered.mcap")
    assert report.frames == {"/can/rig/rx": 2500}
    gaps = [(g.topic, g.after, g.missing) for g in report.losses.gaps]
    assert gaps == [("/can/rig/rx", 1999, 500)]
