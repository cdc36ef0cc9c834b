"""Vectorised block decoding and encoding of CAN frames (numpy) with a DBC's compiled layouts.

cantools decodes one message at a time in Python (about 2 us a frame); a saturated bus and the
re-processing of hour-long recordings need whole blocks at once. :class:`BlockDecoder` reads
every layout :mod:`rigdaq.canmodel.dbc` compiles (integer and IEEE float signals, either byte order,
multiplexed signal sets) as shifts and masks over 64-bit words cut from the frame bytes;
:class:`~rigdaq.canmodel.encoder.BlockEncoder` is its inverse. cantools' ``Message.decode`` is
the reference both are tested against.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import cantools
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.canmodel.dbc import (
    MessageLayout,
    SignalLayout,
    compile_layouts,
    file_key,
    id_text,
    load_dbc,
    message_keys,
)
from rigdaq.canmodel.frames import Frames
from rigdaq.errors import ConfigError

__all__ = [
    "REASON_NO_SET",
    "REASON_TOO_LONG",
    "BlockDecoder",
    "MessageLayout",
    "SignalLayout",
    "compile_layouts",
    "id_text",
    "load_dbc",
]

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
) -> NDArray[np.int64] | NDArray[np.uint64] | NDArray[np.float64]:
    word = _words(data, sig, cache)
    if sig.is_float:
        bits = word >> np.uint64(sig.shift)
        if sig.length == 64:
            return bits.view(np.float64)
        single = (bits & np.uint64(0xFFFFFFFF)).astype(np.uint32).view(np.float32)
        with np.errstate(invalid="ignore"):  # signalling NaN bits widen to a quiet NaN
            return single.astype(np.float64)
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
        keep = raw.dtype.kind == "f" or raw.dtype == np.int64 or sig.length == 64
        value = raw if keep else raw.astype(np.int64)
        if out is None:
            return value
        out[...] = value
        return out
    # float64(raw) * scale (+ offset); raw 0 gives +0.0 either way, so skipping a zero offset
    # keeps cantools' exact results
    phys = np.multiply(raw, sig.scale, dtype=np.float64, out=out)
    if sig.offset or sig.is_float:  # cantools adds the offset: -0.0 + 0.0 is +0.0
        phys += sig.offset
    return phys


def _block_word(block: Frames, big_endian: bool) -> NDArray[np.uint64]:
    order = ">" if big_endian else "<"
    key = f"word{order}"
    cache = block._cache
    if key not in cache:
        data = np.ascontiguousarray(block.data)
        cache[key] = data.view(f"{order}u8")[:, 0].astype(np.uint64)
    word: NDArray[np.uint64] = cache[key]
    return word


def _pad(data: NDArray[np.uint8], width: int) -> NDArray[np.uint8]:
    if data.shape[1] >= width:
        return data
    out = np.zeros((data.shape[0], width), np.uint8)
    out[:, : data.shape[1]] = data
    return out


#: Up to this many messages, ``split`` compares every id with the block; above, it looks only
#: for the ids a block holds.
_SCAN_IDS = 32
#: ``split`` reasons for frames of a known id that are counted, never decoded.
REASON_TOO_LONG = "frame longer than the bus allows"
REASON_NO_SET = "multiplexer value selects no signal set"


class BlockDecoder:
    """Vectorised decoder for every message of a DBC that has a fixed bit layout.

    Parameters
    ----------
    db : cantools Database, str or Path
        The database, or the path of a DBC file.

    Notes
    -----
    Each signal is read as a 64-bit word cut from its first byte (little- or big-endian as the
    DBC says), shifted right by the position of its least significant bit and masked to its
    length; signed signals are sign-extended by (raw XOR 2^(L-1)) - 2^(L-1), IEEE float signals
    reinterpreted as float32 / float64. The physical value is ``float64(raw) * scale + offset``,
    the same floating-point operations cantools does, so results are bit-identical to
    ``Message.decode(data, decode_choices=False)``. Messages are identified by (id, extended);
    a multiplexed message compiles into one fixed layout per signal set (see
    :class:`MessageLayout`), and :meth:`split` sends each frame to the set its multiplexer
    values select. A message that cannot be compiled is refused by :meth:`message` with the
    reason; its frames are counted by :meth:`split`, never decoded.
    """

    def __init__(self, db: cantools.database.can.Database | str | Path) -> None:
        self.path = str(db) if isinstance(db, str | Path) else "DBC"
        self.db = load_dbc(db) if isinstance(db, str | Path) else db
        self.compiled = compile_layouts(self.db)
        self.layouts = self.compiled.layouts
        self._width = {
            k: max([8, *(s.byte + 8 for s in m.signals)]) for k, m in self.layouts.items()
        }
        self._keys = message_keys(self.db)  # one per message, in the DBC's order
        self._by_name: dict[str, list[str]] = {}
        for key in (*self.compiled.keys_of, *self.compiled.unsupported):
            name = key.split("@", 1)[0].rstrip("'")
            self._by_name.setdefault(name, []).append(key)

    @staticmethod
    def cached(path: str | Path) -> BlockDecoder:
        """The decoder of a DBC file, compiled once per path and modification time."""
        return _decoder_cached(*file_key(path))

    def _message_keys(self, ref: str) -> list[str]:
        """The message keys ``ref`` may mean: a key, a unique name, an id or NODE.NAME."""
        if ref in self.compiled.keys_of or ref in self.compiled.unsupported:
            return [ref]
        if ref.lower().startswith("0x"):
            try:
                fid = int(ref, 16)
            except ValueError:
                return []
            ext = len(ref) > 5 or fid > 0x7FF
            return [
                k
                for m, k in zip(self.db.messages, self._keys, strict=True)
                if (m.frame_id, bool(m.is_extended_frame)) == (fid, ext)
            ]
        if "." in ref:
            node, name = ref.split(".", 1)
            return [
                k
                for m, k in zip(self.db.messages, self._keys, strict=True)
                if m.name == name and node in (m.senders or [])
            ]
        return list(self._by_name.get(ref, []))

    def resolve(self, ref: str, signal: str | None = None) -> MessageLayout:
        """The layout a rig file means by message ``ref`` (and, for a multiplexed message, the
        signal set holding ``signal``).

        ``ref`` is a message name where unique in the DBC, else its key (``NAME@0x123``), its id
        (``0x123`` standard, ``0x00000123`` or any id above 0x7FF extended) or ``NODE.NAME``
        (the sender), or a signal-set key ``KEY[MUX=1]``.

        Raises
        ------
        ConfigError
            No such message, an ambiguous reference, a message rigdaq cannot decode (with the
            reason), or no / several signal sets holding ``signal``.
        """
        if ref in self.layouts:
            return self.layouts[ref]
        keys = self._message_keys(ref)
        if not keys:
            raise ConfigError(self.path, ref, ref, "a message of the DBC (name, key or id)")
        if len(keys) > 1:
            raise ConfigError(self.path, ref, ref, f"one message: name one of {', '.join(keys)}")
        key = keys[0]
        if key in self.compiled.unsupported:
            why = self.compiled.unsupported[key]
            raise ConfigError(self.path, key, why, "a message rigdaq can decode in blocks")
        sets = [self.layouts[k] for k in self.compiled.keys_of[key]]
        if len(sets) == 1:
            return sets[0]
        if signal is None:
            choices = ", ".join(m.key for m in sets)
            raise ConfigError(self.path, key, ref, f"one signal set of it: {choices}")
        having = [m for m in sets if any(s.name == signal for s in m.signals)]
        if len(having) == 1:
            return having[0]
        if not having:
            raise ConfigError(self.path, key, signal, f"a signal of message {key}")
        choices = ", ".join(m.key for m in having)
        raise ConfigError(self.path, key, signal, f"a signal of one signal set: name {choices}")

    def message(self, ref: str) -> MessageLayout:
        """The layout of message ``ref`` (a key, a unique name or an id; see :meth:`resolve`).

        Raises KeyError for a message the DBC lacks; ConfigError for one it cannot decode.
        """
        try:
            return self.resolve(ref)
        except ConfigError as exc:
            if not self._message_keys(ref) and ref not in self.layouts:
                raise KeyError(f"DBC has no message {ref!r}") from None
            raise exc

    def decode_message(
        self, name: str, data: ArrayLike, *, scaling: bool = True
    ) -> dict[str, NDArray[Any]]:
        """Decode frames that all carry message ``name``.

        Parameters
        ----------
        name : str
            Message key (see :meth:`resolve`).
        data : array_like
            (n, width) uint8 frame bytes (width >= the message length; shorter frames are
            zero-padded, as cantools' ``allow_truncated`` would not do: check DLC first).
        scaling : bool
            Physical values (True) or raw integers.

        Returns
        -------
        dict
            Signal name -> (n,) array: int64 for raw values and unscaled signals (uint64 for
            unsigned 64-bit ones), float64 for scaled and float ones.
        """
        layout = self.message(name)
        d = np.asarray(data, dtype=np.uint8)
        if d.shape[1] < self._width[layout.key]:
            d = _pad(d, self._width[layout.key])
        cache: _Words = {}
        out: dict[str, NDArray[Any]] = {}
        for sig in layout.signals:
            out[sig.name] = _physical(_extract(d, sig, cache), sig, scaling)
        return out

    def decode_rows(
        self, name: str, block: Frames, rows: NDArray[np.intp], *, scaling: bool = True
    ) -> dict[str, NDArray[Any]]:
        """Decode the frames ``rows`` of ``block`` as message ``name`` (see decode_message).

        Faster than ``decode_message(name, block.data[rows])``: the block's first 8 bytes are
        read as one 64-bit word array, shared by every message of the block.
        """
        layout = self.message(name)
        if block.data.shape[1] != 8 or self._width[layout.key] != 8:
            return self.decode_message(layout.key, block.data[rows], scaling=scaling)
        cache = self._row_words(layout, block, rows)
        return {
            s.name: _physical(_extract(block.data, s, cache), s, scaling) for s in layout.signals
        }

    @staticmethod
    def _row_words(layout: MessageLayout, block: Frames, rows: NDArray[np.intp]) -> _Words:
        """The first 64-bit word of each frame ``rows``, in each byte order ``layout`` uses."""
        return {
            (0, big): _block_word(block, big)[rows]
            for big in {s.big_endian for s in layout.signals}
        }

    def decode_rows_into(
        self,
        name: str,
        block: Frames,
        rows: NDArray[np.intp],
        out: Mapping[str, NDArray[np.float64]],
    ) -> dict[str, NDArray[Any]]:
        """:meth:`decode_rows`, writing the signals named in ``out`` into its float64 arrays.

        Each array of ``out`` receives ``decode_rows(...)[signal]`` as float64 (the same values,
        without the intermediate array); the other signals are returned as by decode_rows.
        """
        layout = self.message(name)
        if block.data.shape[1] != 8 or self._width[layout.key] != 8:
            decoded = self.decode_rows(layout.key, block, rows)
            for sig, dst in out.items():
                dst[...] = decoded.pop(sig)
            return decoded
        cache = self._row_words(layout, block, rows)
        rest: dict[str, NDArray[Any]] = {}
        for s in layout.signals:
            value = _physical(_extract(block.data, s, cache), s, True, out.get(s.name))
            if s.name not in out:
                rest[s.name] = value
        return rest

    def split(
        self,
        block: Frames,
        rejected: dict[tuple[str, str], int] | None = None,
        *,
        max_length: int | None = None,
    ) -> dict[str, NDArray[np.intp]]:
        """Row indices of each message key in ``block`` (data frames only, any DLC).

        Frames of a known id that cannot be decoded are left out and, where ``rejected`` is
        given, counted in it by (message key, reason): frames longer than ``max_length``, the
        bus's data width (8 classic, 64 CAN FD; default the block's width), as a CAN FD frame
        on a bus configured classic, frames of a message rigdaq
        cannot decode, and frames whose multiplexer values select no signal set (cantools
        raises DecodeError on those).
        """
        ok = ~block.is_error & ~block.is_remote
        ids = block.id
        kinds = {False: ok & ~block.is_extended, True: ok & block.is_extended}
        too_long = block.dlc > (block.width if max_length is None else max_length)
        any_long = bool(too_long.any())
        out: dict[str, NDArray[np.intp]] = {}
        for ident in self._idents_in(ids, kinds):
            rows = np.flatnonzero((ids == ident[0]) & kinds[ident[1]])
            if not rows.size:
                continue
            keys = self.compiled.by_id.get(ident)
            if keys is None:
                bad = self.compiled.unsupported_ids.get(ident)
                if bad is not None and rejected is not None:
                    _tally(rejected, bad, self.compiled.unsupported[bad], rows.size)
                continue
            if any_long and too_long[rows].any():
                long_rows = too_long[rows]
                if rejected is not None:
                    base = keys[0].split("[", 1)[0]
                    _tally(rejected, base, REASON_TOO_LONG, int(np.count_nonzero(long_rows)))
                rows = rows[~long_rows]
            if len(keys) == 1 and not self.layouts[keys[0]].selector:
                if rows.size:
                    out[keys[0]] = rows
                continue
            self._split_sets(block, rows, keys, out, rejected)
        return out

    def _idents_in(
        self, ids: NDArray[np.uint32], kinds: dict[bool, NDArray[np.bool_]]
    ) -> list[tuple[int, bool]]:
        """The (id, extended) of the DBC to look for in a block: all of them for a small DBC
        (one comparison each), else those present in the block."""
        known = [*self.compiled.by_id, *self.compiled.unsupported_ids]
        if len(known) <= _SCAN_IDS:
            return known
        present = []
        for ext, mask in kinds.items():
            present += [(int(i), ext) for i in np.unique(ids[mask]).tolist()]
        return [
            i for i in present if i in self.compiled.by_id or i in self.compiled.unsupported_ids
        ]

    def _split_sets(
        self,
        block: Frames,
        rows: NDArray[np.intp],
        keys: tuple[str, ...],
        out: dict[str, NDArray[np.intp]],
        rejected: dict[tuple[str, str], int] | None,
    ) -> None:
        """Rows of a multiplexed message to the signal set their multiplexer values select."""
        layouts = [self.layouts[k] for k in keys]
        data = _pad(block.data[rows], max(self._width[k] for k in keys))
        cache: _Words = {}
        mux: dict[str, NDArray[Any]] = {}
        taken = np.zeros(rows.size, bool)
        for lay in layouts:
            hit = np.ones(rows.size, bool)
            for sig_name, value in lay.selector:
                if sig_name not in mux:
                    mux[sig_name] = _extract(data, lay.signal(sig_name), cache)
                hit &= mux[sig_name] == value
            if hit.any():
                out[lay.key] = rows[hit]
                taken |= hit
        n_bad = rows.size - int(np.count_nonzero(taken))
        if n_bad and rejected is not None:
            _tally(rejected, keys[0].split("[", 1)[0], REASON_NO_SET, n_bad)


@lru_cache(maxsize=16)
def _decoder_cached(path: str, mtime_ns: int) -> BlockDecoder:
    del mtime_ns  # part of the cache key only
    return BlockDecoder(path)


def _tally(counts: dict[tuple[str, str], int], key: str, reason: str, n: int) -> None:
    counts[(key, reason)] = counts.get((key, reason), 0) + n
