"""Helpers of the damage tests: a plain walk of an MCAP's top-level records, the messages of
each chunk (read with the ``mcap`` package, independently of rigdaq), and a run's files."""

from __future__ import annotations

import hashlib
import io
import struct
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import breakup_chunk

from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.message_runs import MessageRun

OP_CHANNEL, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END = 0x04, 0x06, 0x07, 0x0F


def top_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of every top-level record of an undamaged MCAP, in order."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((op, pos, pos + 9 + length))
        if op == 0x02:
            break
        pos += 9 + length
    return out


def chunk_keys(data: bytes) -> list[tuple[int, int, set[tuple[str, int]]]]:
    """(start, end, {(topic, sequence)}) of each chunk, by the ``mcap`` package's reader."""
    topics = {}
    for op, a, b in top_records(data):
        if op == OP_CHANNEL:
            ch = Channel.read(ReadDataStream(io.BytesIO(data[a + 9 : b])))
            topics[ch.id] = ch.topic
    out = []
    for op, a, b in top_records(data):
        if op == OP_CHUNK:
            chunk = Chunk.read(ReadDataStream(io.BytesIO(data[a + 9 : b])))
            keys = {
                (topics[r.channel_id], r.sequence)
                for r in breakup_chunk(chunk, validate_crc=True)
                if isinstance(r, Message)
            }
            out.append((a, b, keys))
    return out


def read_keys(path: Path) -> tuple[set[tuple[str, int]], McapRunReader]:
    """{(topic, sequence)} of every message rigdaq's reader returns, and the reader."""
    reader = McapRunReader(path)
    keys: set[tuple[str, int]] = set()
    for rec in reader.records():
        if isinstance(rec, MessageRun):
            keys.update((rec.channel.topic, int(s)) for s in rec.sequence)
    return keys, reader


def kept_at_least(data: bytes, lo: int, hi: int) -> set[tuple[str, int]]:
    """The messages of every chunk not touching bytes [lo, hi): what a read must keep."""
    out: set[tuple[str, int]] = set()
    for a, b, keys in chunk_keys(data):
        if b <= lo or a >= hi:
            out |= keys
    return out


def snapshot(directory: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under ``directory`` (and '/' for directories)."""
    out = {}
    for p in sorted(directory.rglob("*")):
        rel = str(p.relative_to(directory))
        out[rel] = "/" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out
