"""Fixed-width JSON encoding of CAN frames (MCAP message payloads), vectorised both ways.

Every frame of one data width is written as JSON of the same byte length: numbers are
right-aligned in a fixed field padded with blanks (JSON allows whitespace around any value),
``true`` is padded to the length of ``false``, and the ``data`` array is padded with blanks
after its closing bracket. A block of frames is then one (n, L) byte array built with numpy,
and a block read back is parsed by position after checking every constant byte; anything that
does not match the template (a file edited by another tool) falls back to ``json.loads``.

One frame of classic CAN (data width 8) reads, with the blanks shown::

    {"timestamp":{"sec":1765674123,"nsec":        0},"id":       257,"extended":false,
     "remote":false,"error":false,"fd":false,"brs":false,"esi":false,"dlc": 8,
     "data":[  1,  2,  3,  4,  5,  6,  7,255]}
"""

from __future__ import annotations

import functools
import json
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.canmodel.frames import FLAG_NAMES, Frames
from rigdaq.errors import RecordingError
from rigdaq.record import _kernels

__all__ = ["FRAME_SCHEMA", "decode_frames", "encode_frames", "frame_record_length"]

#: JSON schema of a recorded frame (schema name ``rigdaq.CanFrame``, encoding ``jsonschema``).
FRAME_SCHEMA: dict[str, Any] = {
    "title": "rigdaq.CanFrame",
    "description": "One CAN frame as received or sent by rigdaq (direction: the channel topic).",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "description": "receive/send time since the Unix epoch (also the log time)",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
            "required": ["sec", "nsec"],
        },
        "id": {"type": "integer", "description": "arbitration id (error class bits for errors)"},
        **{name: {"type": "boolean", "description": f"{name} flag"} for name, _ in FLAG_NAMES},
        "dlc": {"type": "integer", "description": "number of data bytes"},
        "data": {
            "type": "array",
            "items": {"type": "integer", "minimum": 0, "maximum": 255},
            "description": "data bytes",
        },
    },
    "required": ["timestamp", "id", *(n for n, _ in FLAG_NAMES), "dlc", "data"],
}

_SEC_WIDTH = 10  # int64 ns / 1e9: up to 9.2e9 s
_ID_WIDTH = 10  # uint32


def _segments(width: int) -> list[tuple[str, Any]]:
    segs: list[tuple[str, Any]] = [
        ("c", '{"timestamp":{"sec":'),
        ("n", ("sec", _SEC_WIDTH)),
        ("c", ',"nsec":'),
        ("n", ("nsec", 9)),
        ("c", '},"id":'),
    ]
    segs.append(("n", ("id", _ID_WIDTH)))
    for name, bit in FLAG_NAMES:
        segs += [("c", f',"{name}":'), ("b", bit)]
    segs += [("c", ',"dlc":'), ("n", ("dlc", 2)), ("c", ',"data":['), ("d", width), ("c", "}")]
    return segs


def frame_record_length(width: int) -> int:
    """Bytes of the JSON of one frame of data width ``width``."""
    return int(_template(width)[0].size)


@functools.lru_cache(maxsize=4)
def _template(width: int) -> tuple[NDArray[np.uint8], NDArray[np.bool_], Any, Any, Any, int]:
    """Blank template, constant mask, number starts/widths, flag starts, data start."""
    parts: list[bytes] = []
    const: list[bool] = []
    num_at, num_w, bool_at = [], [], []
    data_at = 0
    pos = 0
    for kind, arg in _segments(width):
        if kind == "c":
            b = arg.encode()
            flag = True
        elif kind == "n":
            num_at.append(pos)
            num_w.append(arg[1])
            b = b" " * arg[1]
            flag = False
        elif kind == "b":
            bool_at.append(pos)
            b = b" " * 5
            flag = False
        else:
            data_at = pos
            b = b" " * (4 * arg)
            flag = False
        parts.append(b)
        const += [flag] * len(b)
        pos += len(b)
    return (
        np.frombuffer(b"".join(parts), np.uint8).copy(),
        np.array(const, bool),
        np.array(num_at, np.int64),
        np.array(num_w, np.int64),
        np.array(bool_at, np.int64),
        data_at,
    )


def encode_frames(frames: Frames) -> NDArray[np.uint8]:
    """JSON of every frame as an (n, L) uint8 array, L = ``frame_record_length(width)``.

    Raises
    ------
    RecordingError
        A timestamp is negative or a dlc exceeds the data width.
    """
    n, width = len(frames), frames.width
    if n and (frames.t_ns.min() < 0 or int(frames.dlc.max()) > width):
        raise RecordingError(
            "frames with negative timestamps or dlc > data width cannot be recorded"
        )
    tmpl, _, num_at, num_w, bool_at, data_at = _template(width)
    out = np.empty((n, tmpl.size), np.uint8)
    sec, nsec = np.divmod(frames.t_ns, 1_000_000_000)
    numbers = np.column_stack([sec, nsec, frames.id.astype(np.int64), frames.dlc.astype(np.int64)])
    _kernels.encode_kernel(
        tmpl, num_at, num_w, bool_at, data_at, numbers, frames.flags, frames.dlc, frames.data, out
    )
    return out


def _fast_decode(rows: NDArray[np.uint8], width: int) -> Frames | None:
    tmpl, const, num_at, num_w, bool_at, data_at = _template(width)
    n = rows.shape[0]
    numbers = np.empty((n, 4), np.int64)
    flags = np.empty(n, np.uint8)
    data = np.empty((n, width), np.uint8)
    bad = _kernels.decode_kernel(
        np.ascontiguousarray(rows),
        tmpl,
        const,
        num_at,
        num_w,
        bool_at,
        data_at,
        numbers,
        flags,
        data,
    )
    if bad >= 0:
        return None
    t_ns = numbers[:, 0] * 1_000_000_000 + numbers[:, 1]
    return Frames(
        t_ns, numbers[:, 2].astype(np.uint32), flags, numbers[:, 3].astype(np.uint8), data
    )


def _slow_decode(payloads: list[bytes]) -> Frames:
    objs = [json.loads(p) for p in payloads]
    n = len(objs)
    width = 64 if any(len(o["data"]) > 8 for o in objs) else 8
    data = np.zeros((n, width), np.uint8)
    flags = np.zeros(n, np.uint8)
    for i, o in enumerate(objs):
        data[i, : len(o["data"])] = o["data"]
        for name, bit in FLAG_NAMES:
            if o.get(name):
                flags[i] |= bit
    return Frames(
        np.array(
            [o["timestamp"]["sec"] * 1_000_000_000 + o["timestamp"]["nsec"] for o in objs],
            np.int64,
        ),
        np.array([o["id"] for o in objs], np.uint32),
        flags,
        np.array([o["dlc"] for o in objs], np.uint8),
        data,
    )


def decode_frames(payloads: NDArray[np.uint8] | list[bytes]) -> Frames:
    """Frames from JSON payloads: an (n, L) uint8 array of same-length payloads, or a list.

    Raises
    ------
    RecordingError
        A payload is not a recorded frame.
    """
    try:
        if isinstance(payloads, np.ndarray):
            if payloads.shape[0] == 0:
                wide = payloads.shape[1] == frame_record_length(64)
                return Frames.empty(64 if wide else 8)
            for width in (8, 64):
                if payloads.shape[1] == frame_record_length(width):
                    fast = _fast_decode(payloads, width)
                    if fast is not None:
                        return fast
            return _slow_decode([r.tobytes() for r in payloads])
        return _slow_decode(payloads)
    except (ValueError, KeyError, TypeError) as exc:
        raise RecordingError(f"not a recorded CAN frame: {exc}") from exc
