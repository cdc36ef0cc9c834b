"""The one CAN frame record: a block of frames as arrays (ns timestamps, id, flag bits, data).

Acquisition builds it from python-can messages, the decoders read it, the recorder writes it to
the MCAP unchanged and the readers and ``rigdaq process`` get it back, every flag included.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np
from numpy.typing import ArrayLike, NDArray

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
#: python-can ``Message`` attribute of each flag bit.
_MESSAGE_FLAGS = (
    ("is_extended_id", FLAG_EXTENDED),
    ("is_remote_frame", FLAG_REMOTE),
    ("is_error_frame", FLAG_ERROR),
    ("is_fd", FLAG_FD),
    ("bitrate_switch", FLAG_BRS),
    ("error_state_indicator", FLAG_ESI),
)
_FIELDS = ("t_ns", "id", "flags", "dlc", "data")


def _length(m: can.Message) -> int:
    """A message's dlc as a frame's length: an error frame's DLC field carries no length of
    bytes it holds (Vector's BLF error frames hold 8 bytes with a DLC of 102), so it is cut to
    ``len(m.data)``: the error frame is kept, counted, never refused for a field nothing reads.
    A remote frame keeps its dlc (the length it requests, with no data)."""
    return min(m.dlc, len(m.data)) if m.is_error_frame else m.dlc


#: Data width of a block holding a frame longer than 8 bytes (CAN FD).
_FD_WIDTH = 64


def nanoseconds(t: ArrayLike) -> NDArray[np.int64]:
    """Float seconds -> int ns, exact to the nanosecond (whole seconds split off first)."""
    ts = np.asarray(t, np.float64)
    sec = np.floor(ts)
    return sec.astype(np.int64) * 1_000_000_000 + np.rint((ts - sec) * 1e9).astype(np.int64)


def seconds(t_ns: ArrayLike) -> NDArray[np.float64]:
    """ns -> float seconds with one rounding (whole seconds + fraction), so a float time
    rounded to ns by :func:`nanoseconds` comes back as the same float."""
    t = np.asarray(t_ns, np.int64)
    sec, frac = np.divmod(t, 1_000_000_000)
    return sec.astype(np.float64) + frac.astype(np.float64) / 1e9


@dataclass(frozen=True)
class Frames:
    """A block of CAN frames of one bus and direction, exactly as on the bus.

    ``t_ns`` int64 [ns since the Unix epoch], ``id`` uint32 (error frames keep their class
    bits), ``flags`` uint8 of the ``FLAG_*`` bits, ``dlc`` uint8 (the number of data bytes, as
    python-can counts it, also for CAN FD; the requested length of a remote frame), ``data``
    (n, width) uint8 zero-padded after ``dlc``; width is at least 8 (64 where a frame is longer).
    The flag bits read as bool arrays through :attr:`is_extended` and its siblings.
    """

    t_ns: NDArray[np.int64]
    id: NDArray[np.uint32]
    flags: NDArray[np.uint8]
    dlc: NDArray[np.uint8]
    data: NDArray[np.uint8]
    # decoders' per-block cache (64-bit words of the data, float timestamps)
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def width(self) -> int:
        """Data columns (8, or 64 where a frame is CAN FD)."""
        return int(self.data.shape[1])

    @property
    def timestamp(self) -> NDArray[np.float64]:
        """Receive times [s since the Unix epoch] as float (computed once per block)."""
        if "timestamp" not in self._cache:
            self._cache["timestamp"] = seconds(self.t_ns)
        t: NDArray[np.float64] = self._cache["timestamp"]
        return t

    def _flag(self, bit: int) -> NDArray[np.bool_]:
        return (self.flags & np.uint8(bit)) != 0

    @property
    def is_extended(self) -> NDArray[np.bool_]:
        """29-bit identifier."""
        return self._flag(FLAG_EXTENDED)

    @property
    def is_remote(self) -> NDArray[np.bool_]:
        """Remote transmission request."""
        return self._flag(FLAG_REMOTE)

    @property
    def is_error(self) -> NDArray[np.bool_]:
        """Error frame (its class bits in ``id``)."""
        return self._flag(FLAG_ERROR)

    @property
    def is_fd(self) -> NDArray[np.bool_]:
        """CAN FD frame."""
        return self._flag(FLAG_FD)

    @property
    def brs(self) -> NDArray[np.bool_]:
        """CAN FD bit rate switch."""
        return self._flag(FLAG_BRS)

    @property
    def esi(self) -> NDArray[np.bool_]:
        """CAN FD error state indicator."""
        return self._flag(FLAG_ESI)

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
    def from_arrays(
        cls,
        t_ns: ArrayLike,
        id: ArrayLike,
        dlc: ArrayLike,
        data: ArrayLike,
        *,
        extended: ArrayLike = False,
        remote: ArrayLike = False,
        error: ArrayLike = False,
        fd: ArrayLike = False,
        brs: ArrayLike = False,
        esi: ArrayLike = False,
    ) -> Frames:
        """From column arrays and one bool array (or scalar) per flag.

        ``data`` is (n, k) uint8; it is zero-padded to 8 columns, or to 64 where k > 8.
        """
        d = np.asarray(data, np.uint8).reshape(len(np.atleast_1d(t_ns)), -1)
        width = 8 if d.shape[1] <= 8 else _FD_WIDTH
        if d.shape[1] != width:
            padded = np.zeros((d.shape[0], width), np.uint8)
            padded[:, : d.shape[1]] = d
            d = padded
        n = d.shape[0]
        flags = np.zeros(n, np.uint8)
        for value, bit in (
            (extended, FLAG_EXTENDED),
            (remote, FLAG_REMOTE),
            (error, FLAG_ERROR),
            (fd, FLAG_FD),
            (brs, FLAG_BRS),
            (esi, FLAG_ESI),
        ):
            flags |= np.broadcast_to(np.asarray(value, np.bool_), (n,)).astype(np.uint8) * bit
        return cls(
            np.asarray(t_ns, np.int64).reshape(n),
            np.asarray(id, np.uint32).reshape(n),
            flags,
            np.broadcast_to(np.asarray(dlc, np.uint8), (n,)).copy(),
            np.ascontiguousarray(d),
        )

    @classmethod
    def from_messages(cls, messages: Sequence[can.Message], width: int | None = 8) -> Frames:
        """From python-can messages, every flag and byte kept.

        ``width`` is the bus's data width (8 classic, 64 CAN FD); a block holding a longer
        frame is 64 wide (a decoder given the bus's width counts such frames, never decodes
        them). ``None``: 8, or 64 where any frame is CAN FD. An error frame's dlc is at most
        the bytes it holds (see :func:`_length`).
        """
        n = len(messages)
        dlc = [_length(m) for m in messages]
        longest = max((max(len(m.data), k) for m, k in zip(messages, dlc, strict=True)), default=0)
        w = width or (_FD_WIDTH if any(m.is_fd for m in messages) else 8)
        if longest > w:
            w = _FD_WIDTH
        buf = bytearray(n * w)
        for i, m in enumerate(messages):
            buf[i * w : i * w + len(m.data)] = m.data
        flags = np.zeros(n, np.uint8)
        for attr, bit in _MESSAGE_FLAGS:
            flags |= np.fromiter((bool(getattr(m, attr)) for m in messages), np.bool_, n).astype(
                np.uint8
            ) * np.uint8(bit)
        return cls(
            t_ns=nanoseconds(np.fromiter((m.timestamp for m in messages), np.float64, n)),
            id=np.fromiter((m.arbitration_id for m in messages), np.uint32, n),
            flags=flags,
            dlc=np.fromiter(dlc, np.uint8, n),
            data=np.frombuffer(bytes(buf), np.uint8).reshape(n, w).copy(),
        )

    def to_messages(self, channel: str | None = None) -> list[can.Message]:
        """As python-can messages (float-second timestamps)."""
        out = []
        for t, i, f, n, d in zip(
            self.timestamp.tolist(),
            self.id.tolist(),
            self.flags.tolist(),
            self.dlc.tolist(),
            self.data,
            strict=True,
        ):
            remote = bool(f & FLAG_REMOTE)
            out.append(
                can.Message(
                    timestamp=t,
                    arbitration_id=i,
                    is_extended_id=bool(f & FLAG_EXTENDED),
                    is_remote_frame=remote,
                    is_error_frame=bool(f & FLAG_ERROR),
                    is_fd=bool(f & FLAG_FD),
                    bitrate_switch=bool(f & FLAG_BRS),
                    error_state_indicator=bool(f & FLAG_ESI),
                    dlc=n,
                    data=b"" if remote else d[:n].tobytes(),
                    channel=channel,
                    check=False,
                )
            )
        return out

    @classmethod
    def concatenate(cls, blocks: Iterable[Frames]) -> Frames:
        """Join blocks in order (widened to 64 if any block is)."""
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
        """The frames selected by an index, mask or slice, in that order."""
        return Frames(*(getattr(self, f)[index] for f in _FIELDS))
