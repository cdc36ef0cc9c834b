"""Low-level MCAP record building for the recorder: vectorised chunks and message indexes.

The python ``mcap`` Writer builds every message record in Python (about 8 us a frame here),
too slow for ten saturated buses, and closes chunks by size only. This module builds the
records of a whole block of same-length messages as one numpy structured array and leaves
chunk closing (by size and time) to :class:`~rigdaq.record.mcap_writer.McapFile`; the
non-chunk records are written with ``mcap.records``. Layouts follow the MCAP specification
(https://mcap.dev/spec): little-endian, a record is opcode u8, length u64, body.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MAGIC",
    "MESSAGE_HEADER",
    "OP_MESSAGE",
    "OP_MESSAGE_INDEX",
    "message_index_bytes",
    "message_records",
]

MAGIC = b"\x89MCAP0\r\n"
OP_MESSAGE = 0x05
OP_MESSAGE_INDEX = 0x07
#: Bytes of a message record before its data: opcode, length, channel, sequence, two times.
MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8


@lru_cache(maxsize=256)  # building a structured dtype per message was a third of its cost
def _message_dtype(payload: int) -> np.dtype:
    return np.dtype(
        [
            ("op", "u1"),
            ("len", "<u8"),
            ("channel", "<u2"),
            ("sequence", "<u4"),
            ("log_time", "<u8"),
            ("publish_time", "<u8"),
            ("data", "u1", (payload,)),
        ]
    )


def message_records(
    channel: int,
    sequence: NDArray[np.int64],
    log_time: NDArray[np.int64],
    payload: NDArray[np.uint8],
) -> bytes:
    """The Message records of n same-length payloads ((n, L) uint8) on one channel."""
    n, length = payload.shape
    rec = np.empty(n, _message_dtype(length))
    rec["op"] = OP_MESSAGE
    rec["len"] = MESSAGE_HEADER - 9 + length
    rec["channel"] = channel
    rec["sequence"] = (sequence & 0xFFFFFFFF).astype(np.uint32)
    rec["log_time"] = log_time.astype(np.uint64)
    rec["publish_time"] = log_time.astype(np.uint64)
    rec["data"] = payload
    return rec.tobytes()


def message_index_bytes(
    channel: int, log_time: NDArray[np.int64], offset: NDArray[np.int64]
) -> bytes:
    """A Message Index record: (log_time, offset in the uncompressed chunk) per message."""
    pairs = np.empty((log_time.size, 2), "<u8")
    pairs[:, 0] = log_time
    pairs[:, 1] = offset
    body = pairs.tobytes()
    head = np.zeros(1, [("op", "u1"), ("len", "<u8"), ("channel", "<u2"), ("n", "<u4")])
    head["op"] = OP_MESSAGE_INDEX
    head["len"] = 2 + 4 + len(body)
    head["channel"] = channel
    head["n"] = len(body)
    return head.tobytes() + body
