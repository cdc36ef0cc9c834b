"""Streaming MCAP reader for recorded runs: frames in numpy blocks, events, metadata.

rigdaq reads its files with its own record parser rather than the ``mcap`` readers: the
standard ``make_reader`` refuses a truncated file, and the non-seeking reader decodes one
message at a time. :class:`McapRunReader` walks the records in file order, decompresses each
chunk, cuts runs of same-length message records with numpy and parses frame payloads: blocks of
frames (:mod:`rigdaq.record.canblock`, protobuf) or, in recordings made before it, one JSON
frame per message parsed by position (:mod:`rigdaq.record.canjson`). A file that ends early
(kill -9) is read up to its last complete record and ``truncated`` says so; nothing is ever
loaded whole.

Damage is read past, never stopped at: a chunk whose CRC, compression, sizes or records are
wrong is skipped and listed in ``damage`` (its byte range and, where its header survived, its
time span); a record whose opcode or length field is wrong is skipped by searching forward for
the next record whose fields agree with each other (:func:`~rigdaq.record.mcap_records.consistent`),
unless only its length field is wrong: then the record is read by its own inner lengths, where
the record they end at is followed by a consistent one (a channel record so repaired costs
nothing in a file with no other copy of it). Every intact chunk is kept; no length read from
the file sizes an allocation before it is checked against the file's size.
"""

from __future__ import annotations

import contextlib
import io
import json
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Metadata, Schema
from numpy.typing import NDArray

from rigdaq.errors import RecordingError
from rigdaq.record.mcap_format import MAGIC, OP_MESSAGE, OP_MESSAGE_INDEX
from rigdaq.record.mcap_records import (
    KNOWN_OPS,
    MAX_CHUNK_BYTES,
    OP_CHANNEL,
    OP_CHUNK,
    OP_FOOTER,
    OP_METADATA,
    OP_SCHEMA,
    RESYNC_OPS,
    BadRecord,
    Damage,
    consistent,
    decompress,
    implied_length,
)
from rigdaq.record.message_runs import FrameNumbers, FrameRun, MessageRun

__all__ = [
    "McapRunReader",
    "read_events",
    "read_events_counted",
    "read_metadata",
]

_PREFIX = 4096  # bytes of a record's body read to check its fields agree
_WINDOW = 1 << 20  # bytes searched at a time for the next record after damage


class McapRunReader:
    """Read a (possibly truncated or damaged) MCAP file record by record.

    After a full pass, ``truncated`` is True if the file ended before its footer,
    ``valid_bytes`` is the offset just past the last complete record, ``damage`` lists the
    regions skipped (:class:`Damage`); ``corrupt`` is their one-line summary (None if none).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.truncated = False
        self.finished = False
        self.valid_bytes = 0
        self.damage: list[Damage] = []
        self._size = 0
        self._where = 0  # offset of the record being read (damage found later points there)
        self._orphans: dict[int, int] = {}  # messages per channel id without a channel record
        self._trusted: set[int] = set()  # channel ids read from a summary whose CRC matched

    @property
    def corrupt(self) -> str | None:
        """The damaged regions in one line, or None."""
        if not self.damage:
            return None
        return "; ".join(d.describe() for d in self.damage)

    def _damaged(self, offset: int, length: int, reason: str, head: bytes = b"") -> None:
        start = end = None
        if len(head) >= 16:  # a chunk header: its message time span survives a payload error
            start, end = struct.unpack_from("<QQ", head, 0)
            if not 0 <= start <= end < 1 << 62:
                start = end = None
        self.damage.append(Damage(offset, length, reason, start, end))

    # --- top level
    def _plausible_at(self, f: BinaryIO, pos: int) -> bool:
        f.seek(pos)
        head = f.read(9 + _PREFIX)
        if len(head) < 9:
            return False
        op, length = struct.unpack_from("<BQ", head)
        if length > self._size - pos - 9:
            return False
        return consistent(op, head[9:], length)

    def _repaired_length(self, f: BinaryIO, pos: int, op: int) -> int | None:
        """The length of the record at ``pos`` whose length field is damaged, from its own
        inner fields, where the record they delimit is followed by a record whose fields agree
        (or by the end of the file); None where that does not hold."""
        f.seek(pos + 9)
        body = f.read(_PREFIX)
        length = implied_length(op, body)
        if length is None or length > self._size - pos - 9 or not consistent(op, body, length):
            return None
        end = pos + 9 + length
        return length if end == self._size or self._plausible_at(f, end) else None

    def _resync(self, f: BinaryIO, start: int) -> int | None:
        """Offset of the next record at or after ``start`` whose fields agree, or None."""
        pos = start
        while pos < self._size:
            f.seek(pos)
            buf = f.read(_WINDOW + 9)
            if len(buf) < 9:
                return None
            a = np.frombuffer(buf, np.uint8)
            idx = np.flatnonzero(np.isin(a[: len(buf) - 8], RESYNC_OPS))
            idx = idx[(a[idx + 5] | a[idx + 6] | a[idx + 7] | a[idx + 8]) == 0]  # length < 4 GiB
            for i in idx[idx < _WINDOW].tolist():
                if self._plausible_at(f, pos + i):
                    return pos + i
            pos += _WINDOW
        return None

    def _top(self, f: BinaryIO, skip_chunks: bool) -> Iterator[tuple[int, bytes, bool]]:
        """(opcode, body or its first bytes, whole) of each top-level record, past damage."""
        if f.read(len(MAGIC)) != MAGIC:
            raise RecordingError(f"{self.path} is not an MCAP file (bad magic)")
        pos = self.valid_bytes = len(MAGIC)
        while True:
            f.seek(pos)
            head = f.read(9)
            if len(head) < 9:
                self.truncated = True
                return
            op, length = struct.unpack("<BQ", head)
            prefix = f.read(min(length, _PREFIX)) if length <= self._size - pos - 9 else b""
            if op not in KNOWN_OPS or (not prefix and length) or not consistent(op, prefix, length):
                fixed = self._repaired_length(f, pos, op) if op in KNOWN_OPS else None
                if fixed is None:
                    nxt = self._resync(f, pos + 1)
                    if nxt is None:  # a torn last record (a crash), or damage up to the end
                        self.truncated = True
                        return
                    self._damaged(pos, nxt - pos, f"record with opcode {op} and length {length}")
                    pos = nxt
                    continue
                length = fixed  # only its length field was damaged: read it by its own fields
                f.seek(pos + 9)
                prefix = f.read(min(length, _PREFIX))
            self._where = pos
            if op == OP_FOOTER:
                self.finished = True
                self.valid_bytes = pos + 9 + length
                return
            whole = len(prefix) == length
            if not whole and not (skip_chunks and op in (OP_CHUNK, OP_MESSAGE_INDEX)):
                prefix += f.read(length - len(prefix))
                whole = True
            pos += 9 + length
            self.valid_bytes = pos
            yield op, prefix, whole

    def records(self, *, skip_chunks: bool = False) -> Iterator[Any]:
        """Schemas, Channels, Metadata and MessageRuns in file order, past damaged records.

        ``skip_chunks``: chunks are neither decompressed nor checked (only their headers).
        """
        with open(self.path, "rb") as f:
            self._size = f.seek(0, io.SEEK_END)
            self._summary_channels(f)
            f.seek(0)
            for op, body, whole in self._top(f, skip_chunks):
                if op == OP_CHUNK and (skip_chunks or not whole):
                    continue
                try:
                    items = self._parse(op, body)
                except (BadRecord, struct.error, ValueError, UnicodeDecodeError, EndOfFile) as exc:
                    self._damaged(self._where, 9 + len(body), str(exc)[:120], body)
                    continue
                yield from items
        for cid, n in sorted(self._orphans.items()):
            self._damaged(0, 0, f"{n} messages on channel {cid}, whose channel record is lost")

    def _summary_channels(self, f: BinaryIO) -> None:
        """Schemas and channels from a finished file's summary section (their second copy), so
        that a damaged channel record at the start of the file costs no messages."""
        if self._size < 2 * len(MAGIC) + 29:
            return
        f.seek(self._size - len(MAGIC) - 29)
        tail = f.read(29 + len(MAGIC))
        op, length, start, _, crc = struct.unpack_from("<BQQQI", tail)
        if tail[29:] != MAGIC or op != OP_FOOTER or length != 20:
            return
        end = self._size - len(MAGIC) - 29
        if not len(MAGIC) <= start < end or end - start > MAX_CHUNK_BYTES:
            return
        f.seek(start)
        summary, pos = f.read(end - start), 0
        intact = crc != 0 and zlib.crc32(tail[:25], zlib.crc32(summary)) == crc
        while pos + 9 <= len(summary):
            op, length = struct.unpack_from("<BQ", summary, pos)
            body = summary[pos + 9 : pos + 9 + length]
            if op in (OP_SCHEMA, OP_CHANNEL) and consistent(op, body, len(body)):
                with contextlib.suppress(struct.error, ValueError, UnicodeDecodeError, EndOfFile):
                    rec = self._schema_or_channel(op, body)
                    if intact and isinstance(rec, Channel):  # the CRC vouches for this copy
                        self._trusted.add(rec.id)
            pos += 9 + length

    def _parse(self, op: int, body: bytes) -> list[Any]:
        if op == OP_CHUNK:
            return self._chunk(body)
        if op in (OP_SCHEMA, OP_CHANNEL):
            return [self._schema_or_channel(op, body)]
        if op == OP_METADATA:
            return [Metadata.read(ReadDataStream(io.BytesIO(body)))]
        if op == OP_MESSAGE:
            run = self._single(body)
            return [] if run is None else [run]
        return []

    def _schema_or_channel(self, op: int, body: bytes, checked: bool = False) -> Schema | Channel:
        """A schema or channel record; ``checked``: its CRC matched (a chunk's copy)."""
        s = ReadDataStream(io.BytesIO(body))
        if op == OP_SCHEMA:
            schema = Schema.read(s)
            self.schemas[schema.id] = schema
            return schema
        channel = Channel.read(s)
        if checked:
            self._trusted.add(channel.id)
        elif channel.id in self._trusted:  # a checked copy wins over an unchecked one
            return self.channels[channel.id]
        self.channels[channel.id] = channel
        return channel

    def _chunk(self, body: bytes) -> list[Any]:
        _, _, size, crc = struct.unpack_from("<QQQI", body, 0)
        (clen,) = struct.unpack_from("<I", body, 28)
        kind = body[32 : 32 + clen].decode()
        (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
        raw = decompress(kind, body[40 + clen : 40 + clen + dlen], size)
        if len(raw) != size:
            raise BadRecord(f"chunk holds {len(raw)} bytes, its header says {size}")
        if crc and zlib.crc32(raw) != crc:
            raise BadRecord("CRC mismatch")
        return list(self._inner(raw))

    def _inner(self, raw: bytes) -> Iterator[Any]:
        arr = np.frombuffer(raw, np.uint8)
        pos, size = 0, len(raw)
        while pos < size:
            op, length = struct.unpack_from("<BQ", raw, pos)
            if length > size - pos - 9 or (op == OP_MESSAGE and length < 22):
                raise BadRecord(f"record of length {length} at byte {pos} inside the chunk")
            if op == OP_MESSAGE:
                run, pos = self._run(arr, pos, 9 + length)
                if run is not None:
                    yield run
                continue
            body = raw[pos + 9 : pos + 9 + length]
            if op in (OP_SCHEMA, OP_CHANNEL):  # the chunk's CRC vouches for its copy
                yield self._schema_or_channel(op, body, checked=True)
            pos += 9 + length

    def _run(self, arr: NDArray[np.uint8], pos: int, reclen: int) -> tuple[MessageRun | None, int]:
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

    def _single(self, body: bytes) -> MessageRun | None:
        rec = np.zeros(9 + len(body), np.uint8)
        rec[0] = OP_MESSAGE
        rec[9:] = np.frombuffer(body, np.uint8)
        return self._make_run(rec.reshape(1, -1))

    def _make_run(self, v: NDArray[np.uint8]) -> MessageRun | None:
        cid = int(v[0, 9]) | int(v[0, 10]) << 8
        seq = np.ascontiguousarray(v[:, 11:15]).view("<u4")[:, 0].astype(np.int64)
        t = np.ascontiguousarray(v[:, 15:23]).view("<u8")[:, 0].astype(np.int64)
        channel = self.channels.get(cid)
        if channel is None:  # its channel record was damaged: these messages cannot be placed
            self._orphans[cid] = self._orphans.get(cid, 0) + int(v.shape[0])
            return None
        return MessageRun(channel, seq, t, v[:, 31:])

    # --- convenience
    def frame_runs(self, directions: tuple[str, ...] = ("rx", "tx")) -> Iterator[FrameRun]:
        """Every run of recorded frames (``/can/<bus>/<rx|tx>`` channels), in file order."""
        for run in self.can_runs(directions):
            if isinstance(run, FrameRun):
                yield run

    def can_runs(
        self, directions: tuple[str, ...] = ("rx", "tx"), *, decode: tuple[str, ...] = ("rx", "tx")
    ) -> Iterator[FrameRun | FrameNumbers]:
        """Every run of messages on the frame channels (``/can/<bus>/<rx|tx>``), in file
        order: decoded (:class:`FrameRun`) for the directions in ``decode``, only numbered
        (:class:`FrameNumbers`, no frame decoded) for the others. Runs that cannot be read
        are reported as damage and skipped."""
        for rec in self.records():
            if isinstance(rec, MessageRun) and rec.channel.topic.startswith("/can/"):
                topic = rec.channel.topic
                parts = topic.split("/")
                md = rec.channel.metadata
                direction = md.get("direction", parts[-1])
                if direction not in directions or len(parts) < 4:
                    continue
                bus = md.get("bus", parts[2])
                run: FrameRun | FrameNumbers
                try:
                    if direction in decode:
                        run = FrameRun(topic, bus, direction, *rec.frames())
                    else:
                        run = FrameNumbers(topic, bus, direction, *rec.frame_numbers())
                except RecordingError as exc:
                    reason = f"{len(rec)} messages on {topic[:40]}: {exc}"
                    self._damaged(self._where, 0, reason[:160])
                    continue
                yield run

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


_NUMBER = (int, float)
_STEP = {"index": int, "sample": int, "name": str, "type": str, "status": str}
_EVENT_FIELDS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    # kind: (required fields, optional fields) of the data its readers use, with their types
    "step_start": ({}, _STEP),
    "step_end": ({}, _STEP),
    "tare": (
        {"sample_start": int, "sample_stop": int, "applies_from": int},
        {"offsets": list, "cells": list},
    ),
    "zero_drift": ({"signal": (str, int), "drift": dict, "max_abs": _NUMBER}, {}),
}


def _fields_ok(data: dict[str, Any], kind: str) -> bool:
    required, optional = _EVENT_FIELDS.get(kind, ({}, {}))
    for key, kind_of in required.items():
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, kind_of):
            return False
    return all(
        not isinstance(data[k], bool) and isinstance(data[k], t)
        for k, t in optional.items()
        if k in data
    )


def event_of(m: Metadata) -> dict[str, Any] | None:
    """The event a ``rigdaq.event`` metadata record holds, or None if it is not a whole one
    (a damaged record: {kind: str, t_ns: int, data: mapping} with the fields its kind's
    readers use, of their types, is required)."""
    try:
        e = json.loads(m.metadata.get("json", ""))
    except (ValueError, RecursionError):
        return None
    ok = (
        isinstance(e, dict)
        and isinstance(e.get("kind"), str)
        and isinstance(e.get("t_ns"), int)
        and isinstance(e.setdefault("data", {}), dict)
        and _fields_ok(e["data"], e["kind"])
    )
    return e if ok else None


def json_field(m: Metadata, key: str) -> dict[str, Any]:
    """A JSON object stored under ``key`` of a metadata record ({} if absent or damaged)."""
    try:
        value = json.loads(m.metadata.get(key, "{}"))
    except (ValueError, RecursionError):
        return {}
    return value if isinstance(value, dict) else {}


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """The run's events (``/rigdaq/events``), from their metadata copies, in order (damaged
    event records are skipped)."""
    return read_events_counted(path)[0]


def read_events_counted(path: str | Path) -> tuple[list[dict[str, Any]], int]:
    """The run's events and how many event records were skipped as damaged."""
    out, skipped = [], 0
    for m in McapRunReader(path).metadata():
        if m.name == "rigdaq.event":
            e = event_of(m)
            if e is None:
                skipped += 1
            else:
                out.append(e)
    return out, skipped
