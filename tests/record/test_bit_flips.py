"""Single-bit flips in a finished recording, one at a time at 40 seeded places: the
read keeps every frame of every chunk that does not hold the flipped byte (chunk extents from
the intact file), invents none, and says where it skipped."""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import pytest

from rigdaq.config import Rig
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.message_runs import MessageRun
from rigdaq.record.run import RunDir

from .conftest import record_live
from .damage_tools import OP_CHANNEL, OP_CHUNK, OP_DATA_END, chunk_keys, top_records

Key = tuple[str, int]


@pytest.fixture(scope="module")
def small_chunks(rig: Rig, tmp_path_factory: pytest.TempPathFactory) -> RunDir:
    """A live run in 16 KiB chunks (many chunks, each a few blocks of frames), closed by size,
    not by the clock, so where they fall does not depend on the machine's pace."""
    return record_live(
        rig, tmp_path_factory.mktemp("flips"), chunk_size=16 << 10, flush_interval=3600.0
    )


def _frames(path: Path) -> dict[Key, int]:
    """(topic, message sequence) -> CAN frames in it, of every frame message rigdaq reads."""
    out: dict[Key, int] = {}
    for rec in McapRunReader(path).records():
        if isinstance(rec, MessageRun) and rec.channel.topic.startswith("/can/"):
            for s, n in zip(rec.sequence.tolist(), rec.frame_counts().tolist(), strict=True):
                out[(rec.channel.topic, s)] = n
    return out


def _place(data: bytes, rnd: random.Random, seed: int) -> int:
    """Where to flip: a chunk's header (opcode, length, times, sizes, CRC, compression) for
    half the seeds, any record's opcode and length field for a quarter, anywhere for the rest
    (random bytes alone would seldom reach the fields a resync depends on)."""
    records = top_records(data)
    if seed % 4 < 2:
        _, a, _ = rnd.choice([r for r in records if r[0] == OP_CHUNK])
        return a + rnd.randrange(9 + 40 + 4)
    if seed % 4 == 2:
        _, a, _ = rnd.choice(records)
        return a + rnd.randrange(9)
    return rnd.randrange(len(b"\x89MCAP0\r\n"), len(data))


@pytest.mark.parametrize("seed", range(40))
def test_a_flipped_bit_costs_only_the_chunk_holding_it(
    small_chunks: RunDir, tmp_path: Path, seed: int
) -> None:
    clean = small_chunks.mcap.read_bytes()
    chunks = chunk_keys(clean)
    frames = _frames(small_chunks.mcap)
    rnd = random.Random(seed)
    pos = _place(clean, rnd, seed)
    damaged = bytearray(clean)
    damaged[pos] ^= 1 << rnd.randrange(8)
    path = tmp_path / "run.mcap"
    shutil.copyfile(small_chunks.mcap, path)
    path.write_bytes(bytes(damaged))

    got = _frames(path)
    holding = [keys for a, b, keys in chunks if a <= pos < b]
    may_lose = set().union(*holding) if holding else set()
    lost = {k for k in frames if k not in got}
    assert lost <= may_lose, (pos, sorted(lost - may_lose)[:5])
    assert sum(frames[k] for k in lost) <= sum(frames[k] for k in may_lose & frames.keys())
    assert {k: got[k] for k in got.keys() & frames.keys()} == {
        k: frames[k] for k in got.keys() & frames.keys()
    }
    assert got.keys() <= frames.keys()  # nothing invented


def _rx_frames(frames: dict[Key, int], keys: set[Key]) -> int:
    return sum(frames[k] for k in keys if k[0].endswith("/rx"))


@pytest.mark.parametrize("seed", range(100, 110))
def test_process_decodes_every_frame_of_the_intact_chunks(
    small_chunks: RunDir, tmp_path: Path, seed: int
) -> None:
    """The frames process decodes after a flip: those of every chunk not holding it."""
    from rigdaq.record.process import process_mcap

    clean = small_chunks.mcap.read_bytes()
    chunks = chunk_keys(clean)
    frames = _frames(small_chunks.mcap)
    rnd = random.Random(seed)
    # in a chunk past the tare window (samples 100-600, 7 frames each: losing it refuses the
    # tare) and its frames; metadata damage refuses too
    rx = [(a, b, [q for t, q in keys if t.endswith("/rx")]) for a, b, keys in chunks]
    late = [(a, b) for a, b, seq in rx if seq and min(seq) > 600 * 7]
    a, b = rnd.choice(late)
    pos = rnd.randrange(a, b)
    damaged = bytearray(clean)
    damaged[pos] ^= 1 << rnd.randrange(8)
    src = tmp_path / "run.mcap"
    src.write_bytes(bytes(damaged))
    kept = set().union(*(k for a, b, k in chunks if not a <= pos < b))
    res = process_mcap(src, tmp_path, tmp_path / "out.h5")
    assert res.frames >= _rx_frames(frames, kept)
    assert res.frames <= _rx_frames(frames, set(frames))


@pytest.mark.parametrize("seed", range(24))
def test_a_damaged_channel_record_of_an_unfinished_file_costs_nothing(
    small_chunks: RunDir, tmp_path: Path, seed: int
) -> None:
    """kill -9 leaves no summary (the second, CRC-checked copy of the channels): each chunk
    opens with the channel records of its messages, so a flip anywhere in a top-level channel
    record (its topic, id, length, opcode) loses no frame."""
    data = small_chunks.mcap.read_bytes()
    records = top_records(data)
    end = next(a for op, a, _ in records if op == OP_DATA_END)
    unfinished = bytearray(data[:end])  # as the crash leaves it: no data end, no summary
    channels = [(a, b) for op, a, b in records if op == OP_CHANNEL and b <= end]
    rnd = random.Random(seed)
    a, b = rnd.choice(channels)
    pos = a + rnd.randrange(b - a)
    unfinished[pos] ^= 1 << rnd.randrange(8)
    path = tmp_path / "run.mcap.partial"
    path.write_bytes(bytes(unfinished))
    frames = _frames(small_chunks.mcap)
    assert _frames(path) == frames


def test_recover_takes_the_checked_channel_copy(small_chunks: RunDir, tmp_path: Path) -> None:
    """A topic damaged in the top-level channel record of an unfinished file: the recovered
    file (read by the mcap package) has every message under its right topic."""
    from mcap.reader import make_reader

    from rigdaq.record.recover import recover_mcap

    data = small_chunks.mcap.read_bytes()
    records = top_records(data)
    end = next(a for op, a, _ in records if op == OP_DATA_END)
    unfinished = bytearray(data[:end])
    at = unfinished.index(b"/can/rig/rx")
    unfinished[at + 9] ^= 0x01  # '/can/rig/rx' -> '/can/rig/sx': still a consistent record
    src = tmp_path / "run.mcap.partial"
    src.write_bytes(bytes(unfinished))
    recover_mcap(src, tmp_path / "run.mcap")

    def topics(path: Path) -> dict[str, int]:
        with open(path, "rb") as f:
            out: dict[str, int] = {}
            for _, channel, _ in make_reader(f).iter_messages(log_time_order=False):
                out[channel.topic] = out.get(channel.topic, 0) + 1
            return out

    assert topics(tmp_path / "run.mcap") == topics(small_chunks.mcap)


@pytest.fixture(scope="module")
def old_unfinished(rig: Rig, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run recorded as rigdaq wrote them before chunks carried their channel records (the
    channel records at the top level only), cut where kill -9 leaves it: no summary."""
    from rigdaq.record.mcap_file import McapFile

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(McapFile, "_chunk_channels", lambda self, channels: b"")
        run = record_live(
            rig, tmp_path_factory.mktemp("old"), chunk_size=16 << 10, flush_interval=3600.0
        )
    data = run.mcap.read_bytes()
    end = next(a for op, a, _ in top_records(data) if op == OP_DATA_END)
    path = run.path / "run.mcap.partial"
    path.write_bytes(data[:end])
    return path


@pytest.mark.parametrize("bit", [0, 7, 13, 31, 40, 63])
def test_a_damaged_channel_length_field_is_read_by_the_record_s_own_fields(
    old_unfinished: Path, tmp_path: Path, bit: int
) -> None:
    """In a file with no other copy of its channels, a flipped bit in a channel record's length
    field costs nothing: the record's inner lengths give its end, confirmed by the next."""
    path = tmp_path / "run.mcap.partial"
    shutil.copyfile(old_unfinished, path)
    want = _frames(path)
    data = bytearray(path.read_bytes())
    channels = [a for op, a, b in top_records(bytes(data)) if op == OP_CHANNEL]
    frame_channels = [a for a in channels if data[a + 9 + 8 : a + 9 + 13] == b"/can/"]
    a = frame_channels[bit % len(frame_channels)]  # rx or tx
    data[a + 1 + bit // 8] ^= 1 << (bit % 8)
    path.write_bytes(bytes(data))
    assert _frames(path) == want and sum(want.values()) > 10_000
