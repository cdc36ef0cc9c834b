"""Records of an MCAP file as rigdaq reads them: opcodes, the checks that a record's fields
agree (what makes a record found after damage trustworthy), chunk decompression with bounded
sizes, and :class:`Damage`, a region skipped. Used by :mod:`rigdaq.record.mcap_reader`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
import zstandard

from rigdaq.record.mcap_format import OP_MESSAGE_INDEX

__all__ = [
    "KNOWN_OPS",
    "MAX_CHUNK_BYTES",
    "OP_CHANNEL",
    "OP_CHUNK",
    "OP_DATA_END",
    "OP_FOOTER",
    "OP_METADATA",
    "OP_SCHEMA",
    "RESYNC_OPS",
    "BadRecord",
    "Damage",
    "consistent",
    "decompress",
    "implied_length",
]

# MCAP opcodes (https://mcap.dev/spec)
OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_CHUNK = 0x02, 0x03, 0x04, 0x06
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
KNOWN_OPS = frozenset(range(0x01, 0x11))
RESYNC_OPS = np.array(
    [OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_CHUNK, OP_MESSAGE_INDEX, OP_METADATA, OP_DATA_END],
    np.uint8,
)
MAX_CHUNK_BYTES = 1 << 28
"""Largest uncompressed chunk read (256 MiB; rigdaq writes 1 MiB): a larger size is damage."""


@dataclass(frozen=True)
class Damage:
    """A damaged region of a recording that was skipped.

    ``offset`` and ``length`` [bytes] locate it; ``start_ns`` / ``end_ns`` are the message
    time span of the chunk lost where its header survived (else None); ``reason`` says what
    was wrong.
    """

    offset: int
    length: int
    reason: str
    start_ns: int | None = None
    end_ns: int | None = None

    def describe(self) -> str:
        """One line: where, how much and, if known, which time span."""
        span = ""
        if self.start_ns is not None and self.end_ns is not None:
            span = f", messages {self.start_ns / 1e9:.3f}-{self.end_ns / 1e9:.3f} s"
        return f"bytes {self.offset}-{self.offset + self.length}: {self.reason}{span}"


class BadRecord(Exception):
    """A record that cannot be read (internal: becomes a Damage entry)."""


def consistent(op: int, b: bytes, length: int) -> bool:
    """Whether a record's own length fields agree with its ``length`` (``b``: its first bytes).

    This is what makes a record found after damage trustworthy: a random position of
    compressed data passes the search's pre-filter (one of 7 opcodes, a length under 4 GiB)
    about once in 2^37 bytes, and must then match its inner length fields exactly as well.
    """
    u32 = struct.Struct("<I").unpack_from
    try:
        if op == OP_CHUNK:
            (clen,) = u32(b, 28)
            if b[32 : 32 + clen] not in (b"", b"zstd", b"lz4", b"none"):
                return False
            (dlen,) = struct.unpack_from("<Q", b, 32 + clen)
            return bool(40 + clen + dlen == length)
        if op == OP_MESSAGE_INDEX:
            (r,) = u32(b, 2)
            return bool(6 + r == length and r % 16 == 0)
        if op == OP_METADATA:
            (n,) = u32(b, 0)
            (m,) = u32(b, 4 + n)
            return bool(8 + n + m == length)
        if op == OP_SCHEMA:
            (n,) = u32(b, 2)
            (e,) = u32(b, 6 + n)
            (d,) = u32(b, 10 + n + e)
            return bool(14 + n + e + d == length)
        if op == OP_CHANNEL:
            (t,) = u32(b, 4)
            (e,) = u32(b, 8 + t)
            (m,) = u32(b, 12 + t + e)
            return bool(16 + t + e + m == length)
    except struct.error:
        return False
    if op == OP_DATA_END:
        return length == 4
    if op == OP_FOOTER:
        return length == 20
    return True


def implied_length(op: int, b: bytes) -> int | None:
    """The length a record's own inner length fields give (``b``: its first bytes), for the
    records that have them (chunk, metadata, schema, channel); None otherwise."""
    u32 = struct.Struct("<I").unpack_from
    try:
        if op == OP_CHUNK:
            (clen,) = u32(b, 28)
            (dlen,) = struct.unpack_from("<Q", b, 32 + clen)
            return int(40 + clen + dlen)
        if op == OP_METADATA:
            (n,) = u32(b, 0)
            (m,) = u32(b, 4 + n)
            return int(8 + n + m)
        if op == OP_SCHEMA:
            (n,) = u32(b, 2)
            (e,) = u32(b, 6 + n)
            (d,) = u32(b, 10 + n + e)
            return int(14 + n + e + d)
        if op == OP_CHANNEL:
            (t,) = u32(b, 4)
            (e,) = u32(b, 8 + t)
            (m,) = u32(b, 12 + t + e)
            return int(16 + t + e + m)
    except struct.error:
        return None
    return None


def decompress(kind: str, data: bytes, size: int) -> bytes:
    if size > MAX_CHUNK_BYTES:
        raise BadRecord(f"chunk claims {size} bytes uncompressed (at most {MAX_CHUNK_BYTES} read)")
    try:
        if kind in ("", "none"):
            return data
        if kind == "zstd":
            claimed = zstandard.frame_content_size(data)
            if claimed > MAX_CHUNK_BYTES:
                raise BadRecord(f"zstd frame claims {claimed} bytes")
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        if kind == "lz4":
            return bytes(lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size))
    except (zstandard.ZstdError, RuntimeError, ValueError) as exc:
        raise BadRecord(f"{kind} decompression failed ({str(exc)[:80]})") from None
    raise BadRecord(f"unknown chunk compression {kind[:16]!r}")
