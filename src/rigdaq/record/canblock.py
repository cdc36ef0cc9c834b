"""Blocks of CAN frames as one protobuf message each (``rigdaq.CanFrameBlock``), vectorised.

The recorder writes each block of frames it is handed as one MCAP message, columnar: times,
ids, flags, lengths and data each stored contiguously, which zstd compresses to a few bytes a
frame and which costs a handful of numpy operations to build or parse. The message is protobuf
(proto3), its ``FileDescriptorSet`` is the MCAP schema (encoding ``protobuf``), so Foxglove,
protobufjs or any protobuf library decodes it without rigdaq::

    syntax = "proto3";
    package rigdaq;
    message CanFrameBlock {
      fixed64 t0_ns = 1;           // time of the earliest frame [ns since the Unix epoch]
      repeated fixed32 dt_ns = 2;  // per frame: time - t0_ns [ns] (a block spans < 4.29 s)
      repeated fixed32 id = 3;     // per frame: arbitration id (error frames: class bits)
      bytes flags = 4;             // per frame: one byte of FLAG_* bits (rigdaq.canmodel.frames)
      bytes dlc = 5;               // per frame: number of data bytes
      uint32 width = 6;            // data bytes stored per frame: 8, or 64 (CAN FD)
      bytes data = 7;              // width * n bytes, byte-plane order: data[k * n + i] is
                                   // byte k of frame i (zero after its dlc)
    }

The MCAP ``sequence`` of a block message is the channel's count of frames before it, so the
frames of a channel are numbered 0, 1, 2, ... without a gap, as in the older one-message-per-
frame JSON encoding (:mod:`rigdaq.record.canjson`, still read).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from rigdaq.canmodel.frames import Frames
from rigdaq.errors import RecordingError

__all__ = [
    "MAX_FRAMES",
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
    "SCHEMA_NAME",
    "block_frame_count",
    "decode_block",
    "encode_block",
    "file_descriptor_set",
    "split_blocks",
]

SCHEMA_NAME = "rigdaq.CanFrameBlock"
SCHEMA_ENCODING = "protobuf"
MESSAGE_ENCODING = "protobuf"
#: Frames per block message at most (a larger block is split).
MAX_FRAMES = 8192
_SPAN = 1 << 32  # ns a block may span (dt_ns is fixed32)
_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5
# FieldDescriptorProto.Type and .Label values (google/protobuf/descriptor.proto)
_FIXED64, _FIXED32, _BYTES, _UINT32 = 6, 7, 12, 13
_OPTIONAL, _REPEATED = 1, 3
_FIELDS = (
    ("t0_ns", 1, _FIXED64, _OPTIONAL),
    ("dt_ns", 2, _FIXED32, _REPEATED),
    ("id", 3, _FIXED32, _REPEATED),
    ("flags", 4, _BYTES, _OPTIONAL),
    ("dlc", 5, _BYTES, _OPTIONAL),
    ("width", 6, _UINT32, _OPTIONAL),
    ("data", 7, _BYTES, _OPTIONAL),
)


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _tag(field: int, wire: int) -> bytes:
    return _varint(field << 3 | wire)


def _len_field(field: int, data: bytes) -> bytes:
    return _tag(field, _LEN) + _varint(len(data)) + data


def file_descriptor_set() -> bytes:
    """The serialized ``google.protobuf.FileDescriptorSet`` of ``rigdaq.CanFrameBlock``."""
    fields = b"".join(
        _len_field(
            2,
            _len_field(1, name.encode())
            + _tag(3, _VARINT) + _varint(number)
            + _tag(4, _VARINT) + _varint(label)
            + _tag(5, _VARINT) + _varint(kind)
            + _len_field(10, name.encode()),
        )
        for name, number, kind, label in _FIELDS
    )  # fmt: skip
    message = _len_field(1, b"CanFrameBlock") + fields
    file = (
        _len_field(1, b"rigdaq/can_frame_block.proto")
        + _len_field(2, b"rigdaq")
        + _len_field(4, message)
        + _len_field(12, b"proto3")
    )
    return _len_field(1, file)


def split_blocks(frames: Frames) -> Iterator[Frames]:
    """``frames`` in blocks of at most ``MAX_FRAMES`` frames spanning less than 2**32 ns."""
    n = len(frames)
    lo = 0
    while lo < n:
        hi = min(n, lo + MAX_FRAMES)
        t = frames.t_ns[lo:hi]
        over = np.flatnonzero(np.maximum.accumulate(t) - np.minimum.accumulate(t) >= _SPAN)
        if over.size:
            hi = lo + int(over[0])
        yield frames.take(slice(lo, hi))
        lo = hi


def encode_block(frames: Frames) -> bytes:
    """One ``CanFrameBlock`` message of ``frames`` (use :func:`split_blocks` first).

    Raises
    ------
    RecordingError
        A timestamp is negative, a dlc exceeds the data width, or the block spans 2**32 ns.
    """
    n, width = len(frames), frames.width
    if n == 0:
        return b""
    t0 = int(frames.t_ns.min())
    dt = frames.t_ns - t0
    bad = np.flatnonzero((frames.t_ns < 0) | (frames.dlc > width) | (dt >= _SPAN))
    if bad.size:
        k = int(bad[0])
        raise RecordingError(
            f"frame 0x{int(frames.id[k]):X} at {int(frames.t_ns[k]) / 1e9:.6f} s (dlc "
            f"{int(frames.dlc[k])}) cannot be recorded: a recorded frame has a time >= 0 and a "
            f"dlc of at most the data width ({width}), a block spans under 4.29 s"
        )
    planes = np.ascontiguousarray(frames.data.T).tobytes()
    return b"".join(
        (
            _tag(1, _I64),
            t0.to_bytes(8, "little"),
            _len_field(2, dt.astype("<u4").tobytes()),
            _len_field(3, frames.id.astype("<u4").tobytes()),
            _len_field(4, frames.flags.astype(np.uint8).tobytes()),
            _len_field(5, frames.dlc.astype(np.uint8).tobytes()),
            _tag(6, _VARINT),
            _varint(width),
            _len_field(7, planes),
        )
    )


def _read_varint(buf: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if pos >= len(buf) or shift > 63:
            raise RecordingError("not a CanFrameBlock: truncated varint")
        byte = buf[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, pos
        shift += 7


def _parse(buf: bytes) -> dict[int, bytes | int]:
    """Field number -> value (bytes of a length-delimited or fixed field, int of a varint);
    repeated occurrences of a field (packed in parts, or unpacked) are joined."""
    out: dict[int, bytes | int] = {}
    pos, size = 0, len(buf)
    while pos < size:
        key, pos = _read_varint(buf, pos)
        field, wire = key >> 3, key & 7
        value: bytes | int
        if wire == _VARINT:
            value, pos = _read_varint(buf, pos)
        elif wire in (_I64, _I32):
            width = 8 if wire == _I64 else 4
            value, pos = buf[pos : pos + width], pos + width
        elif wire == _LEN:
            length, pos = _read_varint(buf, pos)
            value, pos = buf[pos : pos + length], pos + length
        else:
            raise RecordingError(f"not a CanFrameBlock: wire type {wire}")
        if pos > size:
            raise RecordingError("not a CanFrameBlock: truncated field")
        prev = out.get(field)
        if field in (2, 3) and isinstance(prev, bytes) and isinstance(value, bytes):
            value = prev + value
        out[field] = value
    return out


def block_frame_count(payload: bytes) -> int:
    """Frames in one ``CanFrameBlock`` message."""
    dt = _parse(payload).get(2, b"")
    return len(dt) // 4 if isinstance(dt, bytes) else 0


def _bytes(fields: dict[int, bytes | int], field: int) -> bytes:
    value = fields.get(field, b"")
    if not isinstance(value, bytes):
        raise RecordingError(f"not a CanFrameBlock: field {field} is not bytes")
    return value


def decode_block(payload: bytes) -> Frames:
    """The frames of one ``CanFrameBlock`` message.

    Raises
    ------
    RecordingError
        The payload is not a well-formed block.
    """
    f = _parse(payload)
    t0 = int.from_bytes(_bytes(f, 1) or bytes(8), "little")
    width = f.get(6, 8)
    dt = np.frombuffer(_bytes(f, 2), "<u4")
    n = dt.size
    ids = np.frombuffer(_bytes(f, 3), "<u4")
    flags = np.frombuffer(_bytes(f, 4), np.uint8)
    dlc = np.frombuffer(_bytes(f, 5), np.uint8)
    planes = np.frombuffer(_bytes(f, 7), np.uint8)
    if not isinstance(width, int) or width not in (8, 64):
        raise RecordingError(f"not a CanFrameBlock: data width {width!r}")
    if not ids.size == flags.size == dlc.size == n or planes.size != n * width:
        raise RecordingError("not a CanFrameBlock: columns of different lengths")
    return Frames(
        t0 + dt.astype(np.int64),
        ids.astype(np.uint32),
        flags.copy(),
        dlc.copy(),
        np.ascontiguousarray(planes.reshape(width, n).T),
    )
