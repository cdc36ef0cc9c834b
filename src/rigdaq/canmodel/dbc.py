"""DBC files compiled into fixed bit layouts: loading, message keys, multiplexed signal sets.

:func:`compile_layouts` turns every message of a cantools database into one
:class:`MessageLayout` per signal set (a plain message has one; a multiplexed message one per
combination of multiplexer values cantools can decode), each signal a shift and mask over a
64-bit word; a message that cannot be laid out so is kept with the reason, refused only where a
rig uses it. :mod:`rigdaq.canmodel.codec` decodes and encodes blocks of frames with these layouts.
"""

from __future__ import annotations

import collections
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cantools

from rigdaq.errors import ConfigError
from rigdaq.fileio import read_bytes

__all__ = [
    "MAX_SIGNAL_SETS",
    "Compiled",
    "MessageLayout",
    "SignalLayout",
    "compile_layouts",
    "file_key",
    "id_text",
    "load_dbc",
    "message_keys",
    "read_dbc_text",
]


@dataclass(frozen=True)
class SignalLayout:
    """One signal as a shift and mask over a 64-bit word cut from the frame bytes.

    ``byte`` is the first byte of the word, ``shift`` the position of the signal's least
    significant bit in it; ``big_endian`` words are read most-significant byte first.
    ``is_float`` signals (32 or 64 bits) carry IEEE 754 bits, read as float32 / float64.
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
    is_float: bool = False
    unit: str = ""

    @property
    def is_integer(self) -> bool:
        """True where raw and physical values coincide (counters, status bits, identity floats)."""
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
    """A DBC message (or one signal set of a multiplexed message) with a fixed layout.

    ``key`` names it uniquely in its DBC: the message name where that is unique, else
    ``NAME@0x123`` (standard id, 3 hex digits) or ``NAME@0x00000123`` (extended id, 8 digits);
    a multiplexed message has one layout per signal set, keyed ``KEY[MUX=1]`` (``[A=1,B=2]``
    for extended multiplexing), whose ``selector`` lists the (multiplexer signal, value) pairs
    a frame must carry to have this signal set.
    """

    frame_id: int
    name: str
    length: int
    is_extended: bool
    is_fd: bool
    signals: tuple[SignalLayout, ...]
    key: str = ""
    selector: tuple[tuple[str, int], ...] = ()

    @property
    def ident(self) -> tuple[int, bool]:
        """(frame id, extended): what identifies the message on the bus."""
        return self.frame_id, self.is_extended

    def signal(self, name: str) -> SignalLayout:
        """The signal called ``name`` (KeyError if absent)."""
        for s in self.signals:
            if s.name == name:
                return s
        raise KeyError(f"{self.key or self.name} has no signal {name!r}")


def id_text(frame_id: int, extended: bool) -> str:
    """A frame id as rig files and keys write it: ``0x123`` standard, ``0x00000123`` extended.

    Examples
    --------
    >>> id_text(0x123, False), id_text(0x123, True)
    ('0x123', '0x00000123')
    """
    return f"0x{frame_id:08X}" if extended else f"0x{frame_id:03X}"


def _one_line(text: str) -> str:
    """cantools' whole error text on one line (its messages often span several), the file's
    line that a syntax error quotes cut to 40 characters either side of cantools' ``>>!<<``
    mark (file contents never reach the terminal whole; cantools' own words always do)."""
    text = " | ".join(line.strip() for line in text.splitlines() if line.strip())
    m = re.fullmatch(r'(.*?Invalid syntax at line \d+, column \d+: ")(.*)(")', text)
    if m:
        quoted = m.group(2)
        at = quoted.find(">>!<<")
        at = at if at >= 0 else 0
        lo, hi = max(0, at - 40), min(len(quoted), at + 45)
        cut = ("..." if lo else "") + quoted[lo:hi] + ("..." if hi < len(quoted) else "")
        text = m.group(1) + cut + m.group(3)
    return text


#: Characters of a library's error text a DBC refusal shows: its whole one-line message (the
#: message and signal names it gives), bounded only against a DBC written on one line.
LIBRARY_TEXT_SHOWN = 600


def read_dbc_text(path: str | Path) -> str:
    """The text of a DBC file: UTF-8 where it decodes so, else cp1252 (cantools' own default
    for DBC files, which Windows tools write).

    Raises
    ------
    ConfigError
        Not a regular file of a bounded size, or neither UTF-8 nor cp1252.
    """
    # read_bytes takes regular files of a bounded size only, so a FIFO or a device never
    # reaches cantools.
    data = read_bytes(Path(path))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        pass
    try:
        return data.decode("cp1252")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            path, "", f"byte {exc.start} (0x{data[exc.start]:02X})", "UTF-8 or cp1252 text"
        ) from None


@lru_cache(maxsize=16)
def _load_cached(path: str, mtime_ns: int) -> cantools.database.can.Database:
    del mtime_ns  # part of the cache key only: an edited file is read again
    text = read_dbc_text(path)
    try:
        db = cantools.database.load_string(text, database_format="dbc", strict=True)
    except _PARSE_ERRORS as exc:
        why = _one_line(str(exc) or type(exc).__name__)
        raise ConfigError(path, "", why, "a valid DBC file", limit=LIBRARY_TEXT_SHOWN) from None
    if not isinstance(db, cantools.database.can.Database):
        raise ConfigError(path, "", type(db).__name__, "a CAN database (DBC)")
    return db


#: What cantools raises for a malformed file (its parser's errors are wrapped, its semantic
#: checks raise ValueError/KeyError/IndexError, its bit-layout checks its own Error).
_PARSE_ERRORS = (
    cantools.database.UnsupportedDatabaseFormatError,
    cantools.database.Error,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    UnicodeDecodeError,
)


def load_dbc(path: str | Path) -> cantools.database.can.Database:
    """Load a DBC file with cantools (strict), cached per path and modification time.

    Raises
    ------
    ConfigError
        The file is missing, neither UTF-8 nor cp1252 (:func:`read_dbc_text`) or not a valid
        CAN database (cantools' whole message, on one line, uncut).
    """
    return _load_cached(*file_key(path))


def file_key(path: str | Path) -> tuple[str, int]:
    """A DBC file's cache key: its resolved path and modification time [ns] (ConfigError
    naming the file where it cannot be stat'ed), so an edited file is read again."""
    p = Path(path)
    try:
        mtime = p.stat().st_mtime_ns
    except OSError as exc:
        raise ConfigError(p, "", str(exc), "a readable DBC file") from exc
    return str(p.resolve()), mtime


class _Unsupported(Exception):
    """A message rigdaq cannot decode in blocks, with the reason (refused only when used)."""


def _signal_layout(sig: cantools.database.can.Signal) -> SignalLayout:
    if sig.is_float and sig.length not in (32, 64):
        raise _Unsupported(f"float signal {sig.name} of {sig.length} bits")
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
        raise _Unsupported(f"signal {sig.name} of {sig.length} bits spans more than 8 bytes")
    return SignalLayout(
        name=sig.name,
        byte=first,
        shift=shift,
        length=sig.length,
        signed=bool(sig.is_signed),
        big_endian=big,
        scale=float(sig.scale),
        offset=float(sig.offset),
        is_float=bool(sig.is_float),
        unit=sig.unit or "",
    )


#: Most signal sets one multiplexed message may compile into.
MAX_SIGNAL_SETS = 1024


def _children(msg: cantools.database.can.Message, mux: str | None, value: int | None) -> list:
    """The signals of cantools' codec node (parent ``mux``, multiplexer id ``value``)."""
    return [
        s
        for s in msg.signals
        if s.multiplexer_signal == mux
        and (value is None or (s.multiplexer_ids is not None and value in s.multiplexer_ids))
    ]


def _mux_values(msg: cantools.database.can.Message, mux: cantools.database.can.Signal) -> list:
    """The ids a multiplexer selects (its children's, and its named choices, as cantools)."""
    ids: set[int] = set()
    for s in msg.signals:
        if s.multiplexer_signal == mux.name and s.multiplexer_ids is not None:
            ids.update(s.multiplexer_ids)
    if mux.conversion.choices:
        ids.update(int(k) for k in mux.conversion.choices)
    return sorted(ids)


def _signal_sets(msg: cantools.database.can.Message) -> list[tuple[list, list[tuple[str, int]]]]:
    """Every signal set a frame of ``msg`` can decode to, with its multiplexer selector.

    Follows cantools' decoding: the root signals, then for each multiplexer among the signals
    so far, one branch per id it selects (extended multiplexing nests these); a multiplexer
    that selects no id (no multiplexed signals, no named values) is a plain signal.
    """
    out: list[tuple[list, list[tuple[str, int]]]] = []

    def walk(signals: list, pending: list, selector: list[tuple[str, int]]) -> None:
        if len(out) > MAX_SIGNAL_SETS:
            raise _Unsupported(f"more than {MAX_SIGNAL_SETS} multiplexed signal sets")
        if not pending:
            out.append((signals, selector))
            return
        mux, rest = pending[0], pending[1:]
        values = _mux_values(msg, mux)
        if not values:  # selects nothing: cantools decodes it as a plain signal
            walk(signals, rest, selector)
            return
        if mux.is_float or mux.scale != 1 or mux.offset != 0:
            raise _Unsupported(f"multiplexer {mux.name} is scaled or float")
        for v in values:
            kids = _children(msg, mux.name, v)
            walk(
                signals + kids,
                rest + [k for k in kids if k.is_multiplexer],
                [*selector, (mux.name, v)],
            )

    root = _children(msg, None, None)
    walk(root, [s for s in root if s.is_multiplexer], [])
    return out


@dataclass(frozen=True)
class Compiled:
    """A DBC compiled for block decoding.

    ``layouts`` maps each key to its layout; ``by_id`` each (id, extended) to the keys of its
    signal sets (one for a plain message); ``unsupported`` each message rigdaq cannot decode in
    blocks to the reason (refused only when a rig uses it; its frames are counted, not decoded).
    """

    layouts: dict[str, MessageLayout]
    by_id: dict[tuple[int, bool], tuple[str, ...]]
    unsupported: dict[str, str]
    keys_of: dict[str, tuple[str, ...]]
    unsupported_ids: dict[tuple[int, bool], str]


def message_keys(db: cantools.database.can.Database) -> list[str]:
    """The key of each message of ``db``, in its order (see :class:`MessageLayout`)."""
    names = collections.Counter(m.name for m in db.messages)
    keys: list[str] = []
    for m in db.messages:
        ident = id_text(m.frame_id, bool(m.is_extended_frame))
        key = m.name if names[m.name] == 1 else f"{m.name}@{ident}"
        while key in keys:
            key += "'"
        keys.append(key)
    return keys


def _signal_content(s: cantools.database.can.Signal) -> tuple:
    """What :func:`compile_layouts` reads of a signal."""
    ids = None if s.multiplexer_ids is None else tuple(s.multiplexer_ids)
    choices = tuple(sorted(int(k) for k in s.conversion.choices or ()))
    layout = (s.start, s.length, s.byte_order, s.is_signed, s.is_float, s.scale, s.offset)
    return (s.name, *layout, s.unit, s.is_multiplexer, s.multiplexer_signal, ids, choices)


def _message_content(m: cantools.database.can.Message) -> tuple:
    """What :func:`compile_layouts` reads of a message."""
    signals = tuple(map(_signal_content, m.signals))
    return (m.name, m.frame_id, bool(m.is_extended_frame), m.length, bool(m.is_fd), signals)


class _Content:
    """A database as the cache key of its compile: equal for equal message sets (names, ids,
    lengths and every signal's layout, in order), whichever object or file they came from."""

    def __init__(self, db: cantools.database.can.Database) -> None:
        self.db = db
        self.key = tuple(_message_content(m) for m in db.messages)
        self._hash = hash(self.key)

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Content) and self.key == other.key


def compile_layouts(db: cantools.database.can.Database) -> Compiled:
    """Compile every message of ``db`` (see :class:`Compiled`); never raises for a message.

    Compiled once per process for each message set: a database with the messages of one
    compiled before (the same file, or the same DBC and CANopen mapping) shares its result,
    which no one modifies. ``_compile.cache_info().misses`` counts the compiles.
    """
    return _compile(_Content(db))


@lru_cache(maxsize=32)
def _compile(content: _Content) -> Compiled:
    db = content.db
    layouts: dict[str, MessageLayout] = {}
    by_id: dict[tuple[int, bool], list[str]] = {}
    unsupported: dict[str, str] = {}
    keys_of: dict[str, tuple[str, ...]] = {}
    owner: dict[tuple[int, bool], str] = {}
    for key, m in zip(message_keys(db), db.messages, strict=True):
        ident = (m.frame_id, bool(m.is_extended_frame))
        if ident in owner:
            why = f"{id_text(*ident)} is also message {owner[ident]}"
            unsupported[key] = why
            unsupported.setdefault(owner[ident], f"{id_text(*ident)} is also message {key}")
            continue
        owner[ident] = key
        try:
            sets = _signal_sets(m)
            compiled = [(tuple(_signal_layout(s) for s in sigs), sel) for sigs, sel in sets]
        except _Unsupported as exc:
            unsupported[key] = str(exc)
            continue
        plain = not m.is_multiplexed()
        keys = []
        for sigs, sel in compiled:
            k = key if plain else key + "[" + ",".join(f"{a}={v}" for a, v in sel) + "]"
            layouts[k] = MessageLayout(
                m.frame_id, m.name, m.length, ident[1], bool(m.is_fd), sigs, k, tuple(sel)
            )
            keys.append(k)
        keys_of[key] = tuple(keys)
        by_id[ident] = keys
    bad_ids: dict[tuple[int, bool], str] = {}
    for ident, key in owner.items():
        if key in unsupported:
            bad_ids[ident] = key
            by_id.pop(ident, None)
            for k in keys_of.pop(key, ()):
                layouts.pop(k)
    frozen = {i: tuple(k) for i, k in by_id.items()}
    return Compiled(layouts, frozen, unsupported, keys_of, bad_ids)
