"""Runs of recorded messages as numpy blocks: what :class:`~rigdaq.record.mcap_reader.McapRunReader`
yields for the frame channels, decoded (:class:`FrameRun`) or only numbered
(:class:`FrameNumbers`), and the raw run they come from (:class:`MessageRun`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mcap.records import Channel
from numpy.typing import NDArray

from rigdaq.canmodel.frames import Frames
from rigdaq.errors import RecordingError
from rigdaq.record import canblock
from rigdaq.record.canjson import decode_frames

__all__ = ["FrameNumbers", "FrameRun", "MessageRun"]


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

    def last_frame_ns(self) -> int:
        """[ns] the time of the last frame of these messages (a block's own log time is that
        of its first frame; the recorder writes a channel's frames in time order, so the
        last frame is the latest of the last block; a block that does not parse counts by its
        log time)."""
        first = int(self.log_time.max())
        if self.channel.message_encoding != canblock.MESSAGE_ENCODING:
            return first
        try:
            t = canblock.decode_block(self.payload[-1].tobytes()).t_ns
        except RecordingError:
            return first
        return max(first, int(t.max())) if t.size else first

    def frame_numbers(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The sequence number and message log time [ns] of every frame in these messages,
        without decoding them (frames are numbered per channel; a block message's sequence is
        that of its first frame)."""
        counts = self.frame_counts()
        total = int(counts.sum())
        starts = np.cumsum(counts) - counts
        seq = np.repeat(self.sequence - starts, counts) + np.arange(total, dtype=np.int64)
        return seq, np.repeat(self.log_time, counts)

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


@dataclass(frozen=True)
class FrameNumbers:
    """Frames of one bus and direction, numbered but not decoded: the MCAP sequence number
    and message log time [ns] of each (:meth:`MessageRun.frame_numbers`)."""

    topic: str
    bus: str
    direction: str
    sequence: NDArray[np.int64]
    log_time: NDArray[np.int64]
