"""The recorder's raw frame block (ns timestamps, id, flag bits, dlc, data) and its conversions."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.codec import FrameBlock

__all__ = [
    "FLAG_BRS",
    "FLAG_ERROR",
    "FLAG_ESI",
    "FLAG_EXTENDED",
    "FLAG_FD",
    "FLAG_NAMES",
    "FLAG_REMOTE",
    "Frames",
    "nanoseconds",
    "seconds",
]

FLAG_EXTENDED = 0x01
FLAG_REMOTE = 0x02
FLAG_ERROR = 0x04
FLAG_FD = 0x08
FLAG_BRS = 0x10
FLAG_ESI = 0x20
#: JSON field name of each flag bit, in the order they appear in a recorded frame.
FLAG_NAMES: tuple[tuple[str, int], ...] = (
    ("extended", FLAG_EXTENDED),
    ("remote", FLAG_REMOTE),
    ("error", FLAG_ERROR),
    ("fd", FLAG_FD),
    ("brs", FLAG_BRS),
    ("esi", FLAG_ESI),
)
_FIELDS = ("t_ns", "id", "flags", "dlc", "data")


def nanoseconds(t: NDArray[np.float64]) -> NDArray[np.int64]:
    """Float seconds -> int ns, exact to the nanosecond (whole seconds split off first)."""
    ts = np.asarray(t, np.float64)
    sec = np.floor(ts)
    return sec.astype(np.int64) * 1_000_000_000 + np.rint((ts - sec) * 1e9).astype(np.int64)


def seconds(t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
    """ns -> float seconds with one rounding (whole seconds + fraction), so a float time
    rounded to ns by :meth:`Frames.from_block` comes back as the same float."""
    t = np.asarray(t_ns, np.int64)
    sec, frac = np.divmod(t, 1_000_000_000)
    return sec.astype(np.float64) + frac.astype(np.float64) / 1e9


@dataclass(frozen=True)
class Frames:
    """A block of CAN frames of one bus and direction, as recorded.

    ``t_ns`` int64 [ns since the Unix epoch], ``id`` uint32 (error frames keep their class
    bits), ``flags`` uint8 of the ``FLAG_*`` bits, ``dlc`` uint8 (the number of data bytes, as
    python-can counts it, also for CAN FD), ``data`` (n, width) uint8 zero-padded after ``dlc``;
    width is 8 for classic CAN and 64 where a frame is CAN FD.
    """

    t_ns: NDArray[np.int64]
    id: NDArray[np.uint32]
    flags: NDArray[np.uint8]
    dlc: NDArray[np.uint8]
    data: NDArray[np.uint8]

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def width(self) -> int:
        """Data columns (8 or 64)."""
        return int(self.data.shape[1])

    @classmethod
    def empty(cls, width: int = 8) -> Frames:
        """A block of no frames."""
        z = np.zeros(0, np.int64)
        return cls(
            z,
            z.astype(np.uint32),
            z.astype(np.uint8),
            z.astype(np.uint8),
            np.zeros((0, width), np.uint8),
        )

    @classmethod
    def from_block(cls, block: FrameBlock) -> Frames:
        """From the bus layer's :class:`~rigdaq.bus.codec.FrameBlock` (float seconds -> ns)."""
        flags = (
            block.is_extended.astype(np.uint8) * FLAG_EXTENDED
            | block.is_remote.astype(np.uint8) * FLAG_REMOTE
            | block.is_error.astype(np.uint8) * FLAG_ERROR
            | block.is_fd.astype(np.uint8) * FLAG_FD
            | block.brs.astype(np.uint8) * FLAG_BRS
            | block.esi.astype(np.uint8) * FLAG_ESI
        ).astype(np.uint8)
        data = np.asarray(block.data, np.uint8)
        if data.shape[1] not in (8, 64):
            width = 8 if data.shape[1] < 8 else 64
            padded = np.zeros((data.shape[0], width), np.uint8)
            padded[:, : min(width, data.shape[1])] = data[:, :width]
            data = padded
        return cls(
            t_ns=nanoseconds(block.timestamp),
            id=np.asarray(block.arbitration_id, np.uint32),
            flags=flags,
            dlc=np.asarray(block.dlc, np.uint8),
            data=np.ascontiguousarray(data),
        )

    @classmethod
    def from_messages(cls, messages: Sequence[can.Message]) -> Frames:
        """From python-can messages (CAN FD frames make the block 64 bytes wide)."""
        n = len(messages)
        width = 64 if any(m.is_fd or len(m.data) > 8 for m in messages) else 8
        buf = bytearray(n * width)
        for i, m in enumerate(messages):
            d = bytes(m.data[:width])
            buf[i * width : i * width + len(d)] = d

        def bits(attr: str, bit: int) -> NDArray[np.uint8]:
            v = np.fromiter((bool(getattr(m, attr)) for m in messages), np.bool_, n)
            return v.astype(np.uint8) * np.uint8(bit)

        flags = (
            bits("is_extended_id", FLAG_EXTENDED)
            | bits("is_remote_frame", FLAG_REMOTE)
            | bits("is_error_frame", FLAG_ERROR)
            | bits("is_fd", FLAG_FD)
            | bits("bitrate_switch", FLAG_BRS)
            | bits("error_state_indicator", FLAG_ESI)
        )
        ts = np.fromiter((m.timestamp for m in messages), np.float64, n)
        return cls(
            t_ns=nanoseconds(ts),
            id=np.fromiter((m.arbitration_id for m in messages), np.uint32, n),
            flags=flags.astype(np.uint8),
            dlc=np.fromiter((min(len(m.data), width) for m in messages), np.uint8, n),
            data=np.frombuffer(bytes(buf), np.uint8).reshape(n, width).copy(),
        )

    def to_block(self) -> FrameBlock:
        """As a :class:`~rigdaq.bus.codec.FrameBlock` (ns -> float seconds) for decoding."""
        return FrameBlock(
            timestamp=seconds(self.t_ns),
            arbitration_id=self.id.astype(np.uint32),
            dlc=self.dlc.astype(np.uint8),
            data=self.data,
            is_error=(self.flags & FLAG_ERROR) != 0,
            is_extended=(self.flags & FLAG_EXTENDED) != 0,
            is_remote=(self.flags & FLAG_REMOTE) != 0,
            is_fd=(self.flags & FLAG_FD) != 0,
            brs=(self.flags & FLAG_BRS) != 0,
            esi=(self.flags & FLAG_ESI) != 0,
        )

    def to_messages(self, channel: str | None = None) -> list[can.Message]:
        """As python-can messages."""
        out = []
        for t, i, f, n, d in zip(
            self.t_ns.tolist(),
            self.id.tolist(),
            self.flags.tolist(),
            self.dlc.tolist(),
            self.data,
            strict=True,
        ):
            out.append(
                can.Message(
                    timestamp=t / 1e9,
                    arbitration_id=i,
                    is_extended_id=bool(f & FLAG_EXTENDED),
                    is_remote_frame=bool(f & FLAG_REMOTE),
                    is_error_frame=bool(f & FLAG_ERROR),
                    is_fd=bool(f & FLAG_FD),
                    bitrate_switch=bool(f & FLAG_BRS),
                    error_state_indicator=bool(f & FLAG_ESI),
                    dlc=n,
                    data=d[:n].tobytes(),
                    channel=channel,
                    check=False,
                )
            )
        return out

    @classmethod
    def concatenate(cls, blocks: Iterable[Frames]) -> Frames:
        """Join blocks in order (widened to 64 if any block is CAN FD)."""
        bs = list(blocks)
        if not bs:
            return cls.empty()
        width = max(b.width for b in bs)
        datas = []
        for b in bs:
            d = b.data
            if b.width < width:
                d = np.zeros((len(b), width), np.uint8)
                d[:, : b.width] = b.data
            datas.append(d)
        return cls(
            np.concatenate([b.t_ns for b in bs]),
            np.concatenate([b.id for b in bs]),
            np.concatenate([b.flags for b in bs]),
            np.concatenate([b.dlc for b in bs]),
            np.concatenate(datas),
        )

    def take(self, index: NDArray[np.intp] | NDArray[np.bool_] | slice) -> Frames:
        """The frames selected by an index, mask or slice."""
        return Frames(*(getattr(self, f)[index] for f in _FIELDS))
