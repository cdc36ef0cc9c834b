"""DBC layouts compiled into vectorised block decoding and encoding of CAN frames (numpy).

cantools decodes one message at a time in Python (about 2 us a frame); a saturated bus and the
re-processing of hour-long recordings need whole blocks at once. :class:`BlockDecoder` compiles
every fixed layout of a DBC (integer signals, either byte order, no multiplexing) into shifts and
masks over 64-bit words cut from the frame bytes; :class:`BlockEncoder` is its inverse, used by
tests and the virtual rig. cantools' ``Message.decode`` is the reference both are tested against.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import can
import cantools
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import ConfigError, SignalError

__all__ = [
    "BlockDecoder",
    "BlockEncoder",
    "FrameBlock",
    "MessageLayout",
    "SignalLayout",
    "compile_layouts",
    "load_dbc",
]

#: Bytes of zero padding after the widest frame, so that every 8-byte window fits.
_PAD = 8


@dataclass(frozen=True)
class SignalLayout:
    """One integer signal as a shift and mask over a 64-bit word cut from the frame bytes.

    ``byte`` is the first byte of the word, ``shift`` the position of the signal's least
    significant bit in it; ``big_endian`` words are read most-significant byte first.
    Physical value = raw * ``scale`` + ``offset`` (the DBC's factor and offset).
    """

    name: str
    byte: int
    shift: int
    length: int
    signed: bool
    big_endian: bool
    scale: float
    offset: float

    @property
    def is_integer(self) -> bool:
        """True where raw and physical values coincide (counters, status bits)."""
        return self.scale == 1 and self.offset == 0

    @property
    def raw_min(self) -> int:
        """Smallest representable raw value."""
        return -(1 << (self.length - 1)) if self.signed else 0

    @property
    def raw_max(self) -> int:
        """Largest representable raw value."""
        return (1 << (self.length - 1)) - 1 if self.signed else (1 << self.length) - 1


@dataclass(frozen=True)
class MessageLayout:
    """A DBC message with a fixed layout: id, name, length [bytes], signals."""

    frame_id: int
    name: str
    length: int
    is_extended: bool
    is_fd: bool
    signals: tuple[SignalLayout, ...]

    def signal(self, name: str) -> SignalLayout:
        """The signal called ``name`` (KeyError if absent)."""
        for s in self.signals:
            if s.name == name:
                return s
        raise KeyError(f"{self.name} has no signal {name!r}")


@lru_cache(maxsize=16)
def _load_cached(path: str, mtime_ns: int) -> cantools.database.can.Database:
    del mtime_ns  # part of the cache key only: an edited file is read again
    db = cantools.database.load_file(path, strict=True)
    if not isinstance(db, cantools.database.can.Database):
        raise ConfigError(path, "", type(db).__name__, "a CAN database (DBC)")
    return db


def load_dbc(path: str | Path) -> cantools.database.can.Database:
    """Load a DBC file with cantools (strict), cached per path and modification time.

    Raises
    ------
    ConfigError
        The file is missing or not a valid CAN database.
    """
    p = Path(path)
    try:
        return _load_cached(str(p.resolve()), p.stat().st_mtime_ns)
    except OSError as exc:
        raise ConfigError(p, "", str(exc), "a readable DBC file") from exc
    except (cantools.database.UnsupportedDatabaseFormatError, ValueError) as exc:
        raise ConfigError(p, "", str(exc).splitlines()[0], "a valid DBC file") from exc


def _signal_layout(msg_name: str, sig: cantools.database.can.Signal) -> SignalLayout:
    where = f"{msg_name}.{sig.name}"
    if sig.is_float:
        raise ConfigError("DBC", where, "float signal", "an integer signal (fixed layout)")
    if sig.multiplexer_ids or sig.is_multiplexer:
        raise ConfigError("DBC", where, "multiplexed signal", "a fixed (non-multiplexed) layout")
    # Signals inside the first 8 bytes all read the same word (byte 0), cut once per block.
    if sig.byte_order == "little_endian":
        first, shift = (0, sig.start) if sig.start + sig.length <= 64 else divmod(sig.start, 8)
        big = False
    else:
        msb = 8 * (sig.start // 8) + 7 - sig.start % 8
        lsb = msb + sig.length - 1
        first = 0 if lsb <= 63 else msb // 8
        shift = 63 - (lsb - 8 * first)
        big = True
    if (not big and shift + sig.length > 64) or (big and shift < 0):
        raise ConfigError("DBC", where, f"{sig.length} bits", "a signal within 8 adjacent bytes")
    return SignalLayout(
        name=sig.name,
        byte=first,
        shift=shift,
        length=sig.length,
        signed=bool(sig.is_signed),
        big_endian=big,
        scale=float(sig.scale),
        offset=float(sig.offset),
    )


def compile_layouts(db: cantools.database.can.Database) -> dict[int, MessageLayout]:
    """Compile every message of ``db`` into a :class:`MessageLayout`, keyed by frame id.

    Raises
    ------
    ConfigError
        A message has a float or multiplexed signal (not a fixed integer layout).
    """
    out: dict[int, MessageLayout] = {}
    for m in db.messages:
        sigs = tuple(_signal_layout(m.name, s) for s in m.signals)
        out[m.frame_id] = MessageLayout(
            frame_id=m.frame_id,
            name=m.name,
            length=m.length,
            is_extended=bool(m.is_extended_frame),
            is_fd=bool(m.is_fd),
            signals=sigs,
        )
    return out


@dataclass(frozen=True)
class FrameBlock:
    """A block of received frames as arrays (the raw form every decoder and recorder takes).

    ``data`` is (n, width) uint8, zero-padded after each frame's ``dlc`` bytes; ``width`` is at
    least 8 (64 for CAN FD). Error frames keep their class bits in ``arbitration_id``.
    """

    timestamp: NDArray[np.float64]
    arbitration_id: NDArray[np.uint32]
    dlc: NDArray[np.uint8]
    data: NDArray[np.uint8]
    is_error: NDArray[np.bool_]
    is_extended: NDArray[np.bool_]
    is_remote: NDArray[np.bool_]
    _words: dict[str, NDArray[np.uint64]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __len__(self) -> int:
        return int(self.timestamp.shape[0])

    @classmethod
    def from_messages(cls, messages: Sequence[can.Message], width: int = 8) -> FrameBlock:
        """Pack python-can messages into arrays; frames longer than ``width`` are cut."""
        n = len(messages)
        buf = bytearray(n * width)
        for i, m in enumerate(messages):
            d = m.data[:width]
            buf[i * width : i * width + len(d)] = d
        return cls(
            timestamp=np.fromiter((m.timestamp for m in messages), np.float64, n),
            arbitration_id=np.fromiter((m.arbitration_id for m in messages), np.uint32, n),
            dlc=np.fromiter((m.dlc for m in messages), np.uint8, n),
            data=np.frombuffer(bytes(buf), np.uint8).reshape(n, width),
            is_error=np.fromiter((m.is_error_frame for m in messages), np.bool_, n),
            is_extended=np.fromiter((m.is_extended_id for m in messages), np.bool_, n),
            is_remote=np.fromiter((m.is_remote_frame for m in messages), np.bool_, n),
        )

    @classmethod
    def empty(cls, width: int = 8) -> FrameBlock:
        """A block of no frames."""
        return cls.from_messages([], width)

    @classmethod
    def concatenate(cls, blocks: Iterable[FrameBlock]) -> FrameBlock:
        """Join blocks of the same width in order."""
        bs = list(blocks)
        if not bs:
            return cls.empty()
        return cls(*(np.concatenate([getattr(b, f) for b in bs]) for f in _FIELDS))

    def take(self, index: NDArray[np.intp] | NDArray[np.bool_] | slice) -> FrameBlock:
        """The frames selected by an index, mask or slice, in that order."""
        return FrameBlock(*(getattr(self, f)[index] for f in _FIELDS))


_FIELDS = ("timestamp", "arbitration_id", "dlc", "data", "is_error", "is_extended", "is_remote")


_Words = dict[tuple[int, bool], NDArray[np.uint64]]


def _words(data: NDArray[np.uint8], sig: SignalLayout, cache: _Words) -> NDArray[np.uint64]:
    key = (sig.byte, sig.big_endian)
    if key not in cache:
        window = np.ascontiguousarray(data[:, sig.byte : sig.byte + 8])
        word = window.view(">u8" if sig.big_endian else "<u8")[:, 0]
        cache[key] = word.astype(np.uint64, copy=False)
    return cache[key]


def _extract(
    data: NDArray[np.uint8], sig: SignalLayout, cache: _Words
) -> NDArray[np.int64] | NDArray[np.uint64]:
    word = _words(data, sig, cache)
    if sig.signed:
        # shift the signal's top bit to bit 63, then shift back arithmetically: sign-extended
        up = np.uint64(64 - sig.shift - sig.length)
        return (word << up).view(np.int64) >> np.int64(64 - sig.length)
    raw = word >> np.uint64(sig.shift)
    if sig.length < 64:
        raw &= np.uint64((1 << sig.length) - 1)
    return raw


def _physical(
    raw: NDArray[Any], sig: SignalLayout, scaling: bool, out: NDArray[np.float64] | None = None
) -> NDArray[Any]:
    """Raw integers to the decoded values; written into ``out`` (as float64) when given."""
    if not scaling or sig.is_integer:
        value = raw if raw.dtype == np.int64 or sig.length == 64 else raw.astype(np.int64)
        if out is None:
            return value
        out[...] = value
        return out
    # float64(raw) * scale (+ offset); raw 0 gives +0.0 either way, so skipping a zero offset
    # keeps cantools' exact results
    phys = np.multiply(raw, sig.scale, dtype=np.float64, out=out)
    if sig.offset:
        phys += sig.offset
    return phys


def _block_word(block: FrameBlock, big_endian: bool) -> NDArray[np.uint64]:
    key = ">" if big_endian else "<"
    cache = block._words
    if key not in cache:
        data = np.ascontiguousarray(block.data)
        cache[key] = data.view(f"{key}u8")[:, 0].astype(np.uint64)
    return cache[key]


def _pad(data: NDArray[np.uint8], width: int) -> NDArray[np.uint8]:
    if data.shape[1] >= width:
        return data
    out = np.zeros((data.shape[0], width), np.uint8)
    out[:, : data.shape[1]] = data
    return out


class BlockDecoder:
    """Vectorised decoder for the fixed layouts of a DBC.

    Parameters
    ----------
    db : cantools Database, str or Path
        The database, or the path of a DBC file.

    Notes
    -----
    Each signal is read as a 64-bit word cut from its first byte (little- or big-endian as the
    DBC says), shifted right by the position of its least significant bit and masked to its
    length; signed signals are sign-extended by (raw XOR 2^(L-1)) - 2^(L-1). The physical value is
    ``float64(raw) * scale + offset``, the same floating-point operations cantools does, so
    results are bit-identical to ``Message.decode(data, decode_choices=False)``.
    """

    def __init__(self, db: cantools.database.can.Database | str | Path) -> None:
        self.db = load_dbc(db) if isinstance(db, str | Path) else db
        self.layouts = compile_layouts(self.db)
        self._by_name = {m.name: m for m in self.layouts.values()}
        self._width = {
            m.name: max([8, *(s.byte + 8 for s in m.signals)]) for m in self.layouts.values()
        }

    def message(self, name: str) -> MessageLayout:
        """The layout of message ``name`` (KeyError if absent)."""
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"DBC has no message {name!r}") from None

    def decode_message(
        self, name: str, data: ArrayLike, *, scaling: bool = True
    ) -> dict[str, NDArray[Any]]:
        """Decode frames that all carry message ``name``.

        Parameters
        ----------
        name : str
            DBC message name.
        data : array_like
            (n, width) uint8 frame bytes (width >= the message length; shorter frames are
            zero-padded, as cantools' ``allow_truncated`` would not do: check DLC first).
        scaling : bool
            Physical values (True) or raw integers.

        Returns
        -------
        dict
            Signal name -> (n,) array: int64 for raw values and unscaled signals (uint64 for
            unsigned 64-bit ones), float64 for scaled ones.
        """
        layout = self.message(name)
        d = np.asarray(data, dtype=np.uint8)
        if d.shape[1] < self._width[name]:
            d = _pad(d, self._width[name])
        cache: _Words = {}
        out: dict[str, NDArray[Any]] = {}
        for sig in layout.signals:
            out[sig.name] = _physical(_extract(d, sig, cache), sig, scaling)
        return out

    def decode_rows(
        self, name: str, block: FrameBlock, rows: NDArray[np.intp], *, scaling: bool = True
    ) -> dict[str, NDArray[Any]]:
        """Decode the frames ``rows`` of ``block`` as message ``name`` (see decode_message).

        Faster than ``decode_message(name, block.data[rows])``: the block's first 8 bytes are
        read as one 64-bit word array, shared by every message of the block.
        """
        if block.data.shape[1] != 8 or self._width[name] != 8:
            return self.decode_message(name, block.data[rows], scaling=scaling)
        layout = self.message(name)
        cache = self._row_words(layout, block, rows)
        return {
            s.name: _physical(_extract(block.data, s, cache), s, scaling) for s in layout.signals
        }

    @staticmethod
    def _row_words(layout: MessageLayout, block: FrameBlock, rows: NDArray[np.intp]) -> _Words:
        """The first 64-bit word of each frame ``rows``, in each byte order ``layout`` uses."""
        return {
            (0, big): _block_word(block, big)[rows]
            for big in {s.big_endian for s in layout.signals}
        }

    def decode_rows_into(
        self,
        name: str,
        block: FrameBlock,
        rows: NDArray[np.intp],
        out: Mapping[str, NDArray[np.float64]],
    ) -> dict[str, NDArray[Any]]:
        """:meth:`decode_rows`, writing the signals named in ``out`` into its float64 arrays.

        Each array of ``out`` receives ``decode_rows(...)[signal]`` as float64 (the same values,
        without the intermediate array); the other signals are returned as by decode_rows.
        """
        if block.data.shape[1] != 8 or self._width[name] != 8:
            decoded = self.decode_rows(name, block, rows)
            for sig, dst in out.items():
                dst[...] = decoded.pop(sig)
            return decoded
        layout = self.message(name)
        cache = self._row_words(layout, block, rows)
        rest: dict[str, NDArray[Any]] = {}
        for s in layout.signals:
            value = _physical(_extract(block.data, s, cache), s, True, out.get(s.name))
            if s.name not in out:
                rest[s.name] = value
        return rest

    def split(self, block: FrameBlock) -> dict[str, NDArray[np.intp]]:
        """Row indices of each known message in ``block`` (data frames only, any DLC)."""
        ok = ~block.is_error & ~block.is_remote
        ids = block.arbitration_id
        # data frames with standard / extended ids
        kinds = {False: ok & ~block.is_extended, True: ok & block.is_extended}
        out: dict[str, NDArray[np.intp]] = {}
        for fid, layout in self.layouts.items():
            rows = np.flatnonzero((ids == fid) & kinds[layout.is_extended])
            if rows.size:
                out[layout.name] = rows
        return out


def _check_range(
    name: str, raw: NDArray[Any], sig: SignalLayout, saturate: bool, exact: bool = True
) -> NDArray[Any]:
    lo: float = sig.raw_min
    hi: float = sig.raw_max
    if not exact:
        # float64 rounds 2^63 - 1 up to 2^63: use the largest float that still fits
        lo_f, hi_f = float(lo), float(hi)
        lo = lo_f if int(lo_f) >= lo else np.nextafter(lo_f, 0.0)
        hi = hi_f if int(hi_f) <= hi else np.nextafter(hi_f, 0.0)
    if saturate:
        return np.clip(raw, lo, hi)
    bad = (raw < lo) | (raw > hi)
    if bad.any():
        v = raw[bad][0]
        raise SignalError(
            f"{name}.{sig.name}: raw value {v} outside [{sig.raw_min}, {sig.raw_max}]"
        )
    return raw


class BlockEncoder:
    """Vectorised encoder, the inverse of :class:`BlockDecoder` (tests, virtual rig, setpoints).

    Physical values are converted as cantools does: raw = round((value - offset) / scale), with
    round-half-to-even; out-of-range values raise :class:`~rigdaq.errors.SignalError` unless
    ``saturate=True`` clips them to the representable range (as an amplifier in overload does).
    """

    def __init__(self, db: cantools.database.can.Database | str | Path) -> None:
        self.decoder = BlockDecoder(db)

    def encode(
        self,
        name: str,
        signals: Mapping[str, ArrayLike],
        *,
        scaling: bool = True,
        saturate: bool = False,
    ) -> NDArray[np.uint8]:
        """Frame bytes (n, length) uint8 for message ``name``; missing signals are 0 raw.

        Scalars broadcast against the arrays given; unknown signal names raise KeyError.
        """
        layout = self.decoder.message(name)
        known = {s.name for s in layout.signals}
        extra = set(signals) - known
        if extra:
            raise KeyError(f"{name} has no signal(s) {sorted(extra)}")
        arrays = np.broadcast_arrays(*(np.asarray(v) for v in signals.values()))
        values = dict(zip(signals, arrays, strict=True))
        n = arrays[0].size if arrays else 0
        out = np.zeros((n, layout.length + _PAD), np.uint8)
        for sig in layout.signals:
            if sig.name in values:
                self._pack(out, name, sig, values[sig.name].reshape(n), scaling, saturate)
        return out[:, : layout.length]

    @staticmethod
    def _pack(
        out: NDArray[np.uint8],
        name: str,
        sig: SignalLayout,
        value: NDArray,
        scaling: bool,
        saturate: bool,
    ) -> None:
        v = np.asarray(value)
        if v.dtype.kind in "iu" and (sig.is_integer or not scaling):
            raw = _check_range(name, v, sig, saturate)
        else:
            v = v.astype(np.float64)
            raw_f = np.round((v - sig.offset) / sig.scale) if scaling else v
            if not np.all(np.isfinite(raw_f)):
                raise SignalError(f"{name}.{sig.name}: non-finite value")
            raw_f = _check_range(name, raw_f, sig, saturate, exact=False)
            raw = raw_f.astype(np.int64 if sig.signed else np.uint64)
        word = (raw.astype(np.uint64) & np.uint64((1 << sig.length) - 1)) << np.uint64(sig.shift)
        dt = ">u8" if sig.big_endian else "<u8"
        out[:, sig.byte : sig.byte + 8] |= word.astype(dt).view(np.uint8).reshape(-1, 8)

    def encode_frames(
        self,
        name: str,
        signals: Mapping[str, ArrayLike],
        *,
        timestamps: ArrayLike | None = None,
        channel: str | None = None,
        saturate: bool = False,
    ) -> list[can.Message]:
        """python-can messages for message ``name``, one per row of the signal arrays."""
        layout = self.decoder.message(name)
        data = self.encode(name, signals, saturate=saturate)
        ts = np.zeros(len(data)) if timestamps is None else np.broadcast_to(timestamps, len(data))
        return [
            can.Message(
                timestamp=float(t),
                arbitration_id=layout.frame_id,
                is_extended_id=layout.is_extended,
                is_fd=layout.is_fd,
                data=row.tobytes(),
                channel=channel,
            )
            for t, row in zip(ts, data, strict=True)
        ]
