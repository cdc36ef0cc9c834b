"""Streaming MCAP reader for recorded runs: frames in numpy blocks, events, metadata.

rigdaq reads its files with its own record parser rather than the ``mcap`` readers: the
standard ``make_reader`` refuses a truncated file, and the non-seeking reader decodes one
message at a time. :class:`McapRunReader` walks the records in file order, decompresses each
chunk, cuts runs of same-length message records with numpy and parses frame payloads: blocks of
frames (:mod:`rigdaq.record.canblock`, protobuf) or, in recordings made before it, one JSON
frame per message parsed by position (:mod:`rigdaq.record.canjson`). A file that ends early
(kill -9) is read up to its last complete record and ``truncated`` says so; nothing is ever
loaded whole.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Metadata, Schema
from numpy.typing import NDArray

from rigdaq.errors import RecordingError
from rigdaq.record import canblock
from rigdaq.record.canjson import decode_frames
from rigdaq.record.frames import Frames
from rigdaq.record.mcap_format import MAGIC, OP_MESSAGE

__all__ = ["FrameRun", "McapRunReader", "MessageRun", "read_events", "read_metadata"]

# MCAP opcodes (https://mcap.dev/spec)
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_CHUNK = 0x02, 0x03, 0x04, 0x06
_MESSAGE_INDEX, _OP_METADATA = 0x07, 0x0C


@dataclass(frozen=True)
class MessageRun:
    """Consecutive messages of one channel with payloads of one length.

    ``payload`` is (n, L) uint8; ``sequence`` and ``log_time`` [ns] are int64 (n,).
    """

    channel: Channel
    sequence: NDArray[np.int64]
    log_time: NDArray[np.int64]
    payload: NDArray[np.uint8]

    def __len__(self) -> int:
        return int(self.payload.shape[0])

    def frame_counts(self) -> NDArray[np.int64]:
        """CAN frames in each message: one in the JSON encoding, a block in ``CanFrameBlock``."""
        if self.channel.message_encoding != canblock.MESSAGE_ENCODING:
            return np.ones(len(self), np.int64)
        counts = [canblock.block_frame_count(row.tobytes()) for row in self.payload]
        return np.array(counts, np.int64)

    def frames(self) -> tuple[NDArray[np.int64], Frames]:
        """The frames of a frame channel's messages, with their sequence numbers (frames are
        numbered per channel; a block message's sequence is that of its first frame)."""
        if self.channel.message_encoding != canblock.MESSAGE_ENCODING:
            return self.sequence, decode_frames(np.ascontiguousarray(self.payload))
        blocks = [canblock.decode_block(row.tobytes()) for row in self.payload]
        seq = [s + np.arange(len(b)) for s, b in zip(self.sequence.tolist(), blocks, strict=True)]
        return np.concatenate(seq), Frames.concatenate(blocks)


@dataclass(frozen=True)
class FrameRun:
    """Frames of one bus and direction, with their MCAP sequence numbers."""

    topic: str
    bus: str
    direction: str
    sequence: NDArray[np.int64]
    frames: Frames


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind in ("", "none"):
        return data
    if kind == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if kind == "lz4":
        return bytes(lz4.frame.decompress(data))
    raise RecordingError(f"unsupported MCAP chunk compression {kind!r}")


class McapRunReader:
    """Read a (possibly truncated) MCAP file record by record.

    After a full pass, ``truncated`` is True if the file ended before its footer,
    ``valid_bytes`` is the offset just past the last complete record, ``corrupt`` names a
    chunk whose CRC failed (reading stops there).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.truncated = False
        self.finished = False
        self.valid_bytes = 0
        self.corrupt: str | None = None

    # --- top level
    def _top(self, f: BinaryIO, skip_chunks: bool) -> Iterator[tuple[int, bytes | None, int]]:
        if f.read(len(MAGIC)) != MAGIC:
            raise RecordingError(f"{self.path} is not an MCAP file (bad magic)")
        self.valid_bytes = len(MAGIC)
        while True:
            head = f.read(9)
            if len(head) < 9:
                self.truncated = True
                return
            op, length = struct.unpack("<BQ", head)
            if op == _OP_FOOTER:
                self.finished = True
                self.valid_bytes += 9 + length
                return
            if skip_chunks and op in (_OP_CHUNK, _MESSAGE_INDEX):
                start = f.tell()
                f.seek(length, io.SEEK_CUR)
                if f.tell() - start < length or f.tell() > self._size:
                    self.truncated = True
                    return
                self.valid_bytes += 9 + length
                yield op, None, self.valid_bytes
                continue
            body = f.read(length)
            if len(body) < length:
                self.truncated = True
                return
            self.valid_bytes += 9 + length
            yield op, body, self.valid_bytes

    def records(self, *, skip_chunks: bool = False) -> Iterator[Any]:
        """Schemas, Channels, Metadata and MessageRuns in file order."""
        with open(self.path, "rb") as f:
            self._size = f.seek(0, io.SEEK_END)
            f.seek(0)
            for op, body, _ in self._top(f, skip_chunks):
                if body is None:
                    continue
                if op == _OP_CHUNK:
                    runs = self._chunk(body)
                    if runs is None:
                        return
                    yield from runs
                elif op in (_OP_SCHEMA, _OP_CHANNEL):
                    yield self._schema_or_channel(op, body)
                elif op == _OP_METADATA:
                    yield Metadata.read(ReadDataStream(io.BytesIO(body)))
                elif op == OP_MESSAGE:
                    yield self._single(body)

    def _schema_or_channel(self, op: int, body: bytes) -> Schema | Channel:
        s = ReadDataStream(io.BytesIO(body))
        if op == _OP_SCHEMA:
            schema = Schema.read(s)
            self.schemas[schema.id] = schema
            return schema
        channel = Channel.read(s)
        self.channels[channel.id] = channel
        return channel

    def _chunk(self, body: bytes) -> list[Any] | None:
        _, _, size, crc = struct.unpack_from("<QQQI", body, 0)
        (clen,) = struct.unpack_from("<I", body, 28)
        kind = body[32 : 32 + clen].decode()
        (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
        data = body[40 + clen : 40 + clen + dlen]
        try:
            raw = _decompress(kind, data, size)
        except (zstandard.ZstdError, RuntimeError) as exc:
            self.corrupt = f"chunk ending at byte {self.valid_bytes}: {exc}"
            return None
        if crc and zlib.crc32(raw) != crc:
            self.corrupt = f"chunk ending at byte {self.valid_bytes}: CRC mismatch"
            return None
        return list(self._inner(raw))

    def _inner(self, raw: bytes) -> Iterator[Any]:
        arr = np.frombuffer(raw, np.uint8)
        pos, size = 0, len(raw)
        while pos < size:
            op, length = struct.unpack_from("<BQ", raw, pos)
            if op == OP_MESSAGE:
                run, pos = self._run(arr, pos, 9 + length)
                yield run
                continue
            body = raw[pos + 9 : pos + 9 + length]
            if op in (_OP_SCHEMA, _OP_CHANNEL):
                yield self._schema_or_channel(op, body)
            pos += 9 + length

    def _run(self, arr: NDArray[np.uint8], pos: int, reclen: int) -> tuple[MessageRun, int]:
        """The longest run of records like the one at ``pos`` (same length and channel).

        Candidates are checked in growing windows, so a chunk of many short runs costs no more
        than one pass over it.
        """
        kmax = (arr.size - pos) // reclen
        view = arr[pos : pos + kmax * reclen].reshape(kmax, reclen)
        ref = view[0, :11]
        k, window = 1, 64
        while k < kmax:
            w = view[k : min(kmax, k + window), :11]
            same = np.all(w == ref, axis=1)
            if not same.all():
                k += int(np.argmin(same))
                break
            k += w.shape[0]
            window *= 2
        return self._make_run(view[:k]), pos + k * reclen

    def _single(self, body: bytes) -> MessageRun:
        rec = np.zeros(9 + len(body), np.uint8)
        rec[0] = OP_MESSAGE
        rec[9:] = np.frombuffer(body, np.uint8)
        return self._make_run(rec.reshape(1, -1))

    def _make_run(self, v: NDArray[np.uint8]) -> MessageRun:
        cid = int(v[0, 9]) | int(v[0, 10]) << 8
        seq = np.ascontiguousarray(v[:, 11:15]).view("<u4")[:, 0].astype(np.int64)
        t = np.ascontiguousarray(v[:, 15:23]).view("<u8")[:, 0].astype(np.int64)
        channel = self.channels.get(cid)
        if channel is None:
            raise RecordingError(f"{self.path}: message on unknown channel {cid}")
        return MessageRun(channel, seq, t, v[:, 31:])

    # --- convenience
    def frame_runs(self, directions: tuple[str, ...] = ("rx", "tx")) -> Iterator[FrameRun]:
        """Every run of recorded frames (``/can/<bus>/<rx|tx>`` channels), in file order."""
        for rec in self.records():
            if isinstance(rec, MessageRun) and rec.channel.topic.startswith("/can/"):
                md = rec.channel.metadata
                direction = md.get("direction", rec.channel.topic.split("/")[-1])
                if direction not in directions:
                    continue
                yield FrameRun(
                    rec.channel.topic,
                    md.get("bus", rec.channel.topic.split("/")[2]),
                    direction,
                    *rec.frames(),
                )

    def metadata(self) -> list[Metadata]:
        """Every metadata record, in file order (chunks are skipped, not decompressed)."""
        return [r for r in self.records(skip_chunks=True) if isinstance(r, Metadata)]


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Metadata records of a run's MCAP by name (the last of each name; events excluded)."""
    out: dict[str, dict[str, str]] = {}
    for m in McapRunReader(path).metadata():
        if m.name != "rigdaq.event":
            out[m.name] = dict(m.metadata)
    return out


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """The run's events (``/rigdaq/events``), from their metadata copies, in order."""
    out = []
    for m in McapRunReader(path).metadata():
        if m.name == "rigdaq.event":
            out.append(json.loads(m.metadata["json"]))
    return out
