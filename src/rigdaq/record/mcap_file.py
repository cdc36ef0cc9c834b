"""A synchronous MCAP file writer whose chunks close by size or on request, with fsync.

Used by the recorder's writer thread (:mod:`rigdaq.record.mcap_writer`) and by recovery.
Schemas and channels are written outside chunks, at once, so that every chunk that reaches the
disk can be read without the summary; metadata records go out at once too. ``flush`` closes the
open chunk, writes it with its message indexes and fsyncs the file.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, BinaryIO

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from numpy.typing import NDArray

from rigdaq import __version__
from rigdaq.record.mcap_format import (
    MAGIC,
    MESSAGE_HEADER,
    OP_MESSAGE,
    message_index_bytes,
    message_records,
)

__all__ = ["COMPRESSIONS", "McapFile"]

COMPRESSIONS = ("zstd", "lz4", "none")
#: A message record's head: opcode, length, channel, sequence, log and publish time.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
PROFILE = "rigdaq"
LIBRARY = f"rigdaq/{__version__}"


@dataclass
class _Chunk:
    parts: list[bytes] = field(default_factory=list)
    size: int = 0
    start: int = 0
    end: int = 0
    count: int = 0
    index: dict[int, list[tuple[NDArray[np.int64], NDArray[np.int64]]]] = field(
        default_factory=dict
    )


def _compress(kind: str, data: bytes) -> bytes:
    if kind == "zstd":
        return zstandard.ZstdCompressor(level=3).compress(data)
    if kind == "lz4":
        return bytes(lz4.frame.compress(data))
    return data


class McapFile:
    """Write an MCAP file record by record (one thread only).

    Parameters
    ----------
    stream : binary file
        Opened for writing (unbuffered is best: chunks are written whole); not closed here.
    chunk_size : int
        Uncompressed bytes after which the open chunk is closed.
    compression : str
        ``zstd`` (default), ``lz4`` or ``none``.
    fsync : bool
        fsync the file after every chunk, metadata record and at the end.
    """

    def __init__(
        self,
        stream: BinaryIO,
        *,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        fsync: bool = True,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")
        self.stream = stream
        self.chunk_size = chunk_size
        self.compression = compression
        self.fsync_enabled = fsync
        self.offset = 0
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.sequence: dict[int, int] = {}
        self.stats = Statistics(
            message_count=0,
            schema_count=0,
            channel_count=0,
            attachment_count=0,
            metadata_count=0,
            chunk_count=0,
            message_start_time=0,
            message_end_time=0,
            channel_message_counts={},
        )
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self._chunk = _Chunk()
        self.finished = False

    def _write(self, data: bytes | memoryview) -> None:
        view = memoryview(data)
        while view.nbytes:
            n = self.stream.write(view)
            if n is None:
                n = 0
            view = view[n:]
            self.offset += n

    def _record(self, rec: Any) -> bytes:
        b = RecordBuilder()
        rec.write(b)
        return bytes(b.end())

    def sync(self) -> None:
        """Hand buffered bytes to the OS and, if enabled, fsync them to the disk."""
        self.stream.flush()
        if self.fsync_enabled:
            os.fsync(self.stream.fileno())

    def start(self) -> None:
        """Magic and Header."""
        self._write(MAGIC)
        self._write(self._record(Header(profile=PROFILE, library=LIBRARY)))

    def register_schema(
        self, name: str, schema: Mapping[str, Any] | bytes, encoding: str = "jsonschema"
    ) -> int:
        """A schema: a JSON schema (a mapping), or ``schema`` bytes as they are (a protobuf
        FileDescriptorSet with ``encoding="protobuf"``, say); returns its id."""
        sid = len(self.schemas) + 1
        data = schema if isinstance(schema, bytes) else json.dumps(schema).encode()
        s = Schema(id=sid, name=name, encoding=encoding, data=data)
        self.schemas[sid] = s
        self.stats.schema_count += 1
        self._write(self._record(s))
        return sid

    def register_channel(
        self,
        topic: str,
        schema_id: int,
        metadata: Mapping[str, str] | None = None,
        message_encoding: str = "json",
    ) -> int:
        """A channel (JSON-encoded unless ``message_encoding`` says otherwise); returns its id."""
        cid = len(self.channels) + 1
        c = Channel(
            id=cid,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata or {}),
        )
        self.channels[cid] = c
        self.sequence[cid] = 0
        self.stats.channel_count += 1
        self._write(self._record(c))
        return cid

    def add_messages(
        self,
        channel: int,
        log_time: NDArray[np.int64],
        payload: NDArray[np.uint8],
        sequence: NDArray[np.int64] | None = None,
    ) -> None:
        """Append n same-length payloads ((n, L) uint8) with their log times [ns].

        ``sequence`` defaults to the channel's running count 0, 1, 2, ...
        """
        n = int(payload.shape[0])
        if n == 0:
            return
        seq = (
            self.sequence[channel] + np.arange(n, dtype=np.int64)
            if sequence is None
            else np.asarray(sequence, np.int64)
        )
        self.sequence[channel] = int(seq[-1]) + 1
        recs = message_records(channel, seq, log_time, payload)
        offs = self._chunk.size + (len(recs) // n) * np.arange(n, dtype=np.int64)
        self._append(channel, np.asarray(log_time, np.int64), offs, recs)

    def add_message_list(
        self, channel: int, log_times: Sequence[int], payloads: Sequence[bytes]
    ) -> None:
        """Append payloads of any lengths with their log times [ns] (sequence: the channel's
        running count); one record each, built without numpy (for short runs of JSON)."""
        n = len(payloads)
        if n == 0:
            return
        seq0, head, body = self.sequence[channel], _MESSAGE_HEAD.pack, MESSAGE_HEADER - 9
        recs = [
            head(OP_MESSAGE, body + len(p), channel, (seq0 + k) & 0xFFFFFFFF, t, t) + p
            for k, (t, p) in enumerate(zip(log_times, payloads, strict=True))
        ]
        self.sequence[channel] = seq0 + n
        sizes = np.fromiter(map(len, recs), np.int64, n)
        offs = self._chunk.size + np.cumsum(sizes) - sizes
        self._append(channel, np.asarray(log_times, np.int64), offs, b"".join(recs))

    def _append(
        self, channel: int, log_time: NDArray[np.int64], offs: NDArray[np.int64], recs: bytes
    ) -> None:
        """Add message records (at chunk offsets ``offs``) to the open chunk and the counts;
        close the chunk when it is full."""
        n = int(log_time.size)
        ck = self._chunk
        ck.index.setdefault(channel, []).append((log_time, offs))
        ck.parts.append(recs)
        ck.size += len(recs)
        lo, hi = int(log_time.min()), int(log_time.max())
        ck.start = lo if ck.count == 0 else min(ck.start, lo)
        ck.end = hi if ck.count == 0 else max(ck.end, hi)
        ck.count += n
        st = self.stats
        st.message_start_time = lo if st.message_count == 0 else min(st.message_start_time, lo)
        st.message_end_time = max(st.message_end_time, hi)
        st.message_count += n
        st.channel_message_counts[channel] = st.channel_message_counts.get(channel, 0) + n
        if ck.size >= self.chunk_size:
            self.close_chunk()

    def add_message(self, channel: int, log_time: int, data: bytes) -> None:
        """Append one message."""
        self.add_message_list(channel, [log_time], [data])

    @property
    def chunk_pending(self) -> int:
        """Messages in the open chunk."""
        return self._chunk.count

    def _chunk_channels(self, channels: list[int]) -> bytes:
        """The Schema and Channel records of ``channels``, to open a chunk holding their
        messages: inside the chunk they are CRC-checked with it, so a damaged top-level
        channel record (an unfinished file has no summary copy) costs no intact chunk."""
        schemas = sorted({self.channels[c].schema_id for c in channels} - {0})
        recs = [self._record(self.schemas[s]) for s in schemas if s in self.schemas]
        return b"".join(recs + [self._record(self.channels[c]) for c in channels])

    def close_chunk(self) -> None:
        """Compress and write the open chunk (opened by the schema and channel records of its
        messages) and its message indexes (no fsync)."""
        ck = self._chunk
        if ck.count == 0:
            return
        head = self._chunk_channels(sorted(ck.index))
        raw = head + b"".join(ck.parts)
        data = _compress(self.compression, raw)
        chunk = Chunk(
            compression="" if self.compression == "none" else self.compression,
            data=data,
            message_start_time=ck.start,
            message_end_time=ck.end,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        start = self.offset
        self._write(self._record(chunk))
        chunk_length = self.offset - start
        offsets: dict[int, int] = {}
        index_start = self.offset
        for cid, pieces in ck.index.items():
            offsets[cid] = self.offset
            t = np.concatenate([p[0] for p in pieces])
            o = np.concatenate([p[1] for p in pieces]) + len(head)
            self._write(message_index_bytes(cid, t, o))
        self.chunk_indexes.append(
            ChunkIndex(
                message_start_time=ck.start,
                message_end_time=ck.end,
                chunk_start_offset=start,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=self.offset - index_start,
                compression=chunk.compression,
                compressed_size=len(data),
                uncompressed_size=len(raw),
            )
        )
        self.stats.chunk_count += 1
        self._chunk = _Chunk()

    def flush(self) -> None:
        """Close the open chunk, write it and fsync."""
        self.close_chunk()
        self.sync()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A Metadata record (written at once, outside chunks, then fsynced)."""
        start = self.offset
        self._write(self._record(Metadata(name=name, metadata=dict(data))))
        self.metadata_indexes.append(
            MetadataIndex(offset=start, length=self.offset - start, name=name)
        )
        self.stats.metadata_count += 1
        self.sync()

    def finish(self) -> None:
        """Close the chunk; write DataEnd, the summary, footer and magic; fsync."""
        self.close_chunk()
        self._write(self._record(DataEnd(data_section_crc=0)))
        summary_start = self.offset
        groups: list[tuple[Opcode, list[Any]]] = [
            (Opcode.SCHEMA, list(self.schemas.values())),
            (Opcode.CHANNEL, list(self.channels.values())),
            (Opcode.STATISTICS, [self.stats]),
            (Opcode.CHUNK_INDEX, self.chunk_indexes),
            (Opcode.METADATA_INDEX, self.metadata_indexes),
        ]
        b = RecordBuilder()
        offsets = []
        for op, recs in groups:
            if not recs:
                continue
            g0 = b.count
            for r in recs:
                r.write(b)
            offsets.append(SummaryOffset(op, summary_start + g0, b.count - g0))
        offset_start = summary_start + b.count
        for so in offsets:
            so.write(b)
        summary = bytes(b.end())
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), crc)
        self._write(summary)
        self._write(self._record(Footer(summary_start, offset_start, crc)))
        self._write(MAGIC)
        self.sync()
        self.finished = True
