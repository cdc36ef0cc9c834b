"""Bus logs of other loggers read as rigdaq frame blocks: BLF, ASC, candump ``-l`` and MF4.

BLF (Vector), ASC (Vector, text), can-utils ``.log`` (``candump -l``), TRC and python-can's CSV
go through python-can's readers; MF4 bus logging (``CAN_DataFrame``, ``CAN_ErrorFrame`` and
``CAN_RemoteFrame`` channel groups, as CANape, asammdf, python-can's ``MF4Writer`` and
``rigdaq export`` write them) is read with asammdf, one channel group at a time, vectorised.
Each block is the frames of one log channel and direction, in the log's order.
"""

from __future__ import annotations

import gc
import logging
import math
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from rigdaq.canmodel.frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    Frames,
)
from rigdaq.errors import ConfigError

__all__ = ["FORMATS", "LogBlock", "LogDamage", "LogRead", "log_format", "read_log"]

#: File suffix -> format name.
FORMATS = {
    ".blf": "blf",
    ".asc": "asc",
    ".log": "candump",
    ".trc": "trc",
    ".csv": "python-can csv",
    ".mf4": "mf4",
}
#: Format -> what a file of it holds, for a refusal's "expected ...".
EXPECTED = {
    "blf": "a Vector BLF (binary logging file, starting 'LOGG')",
    "asc": "a Vector ASC log: a `date` header, then `time channel id Rx|Tx d dlc bytes` lines",
    "candump": "a candump -l log: `(time) channel id#data` lines",
    "trc": "a PEAK TRC log (file version 1.0 to 2.1)",
    "python-can csv": "a python-can CSV log: `timestamp,arbitration_id,extended,remote,error,"
    "dlc,data` lines",
    "mf4": "an MDF4 file (starting 'MDF     ') with CAN bus logging channel groups",
}
#: Text formats whose writers end every line: an unterminated last line is the file cut short.
#: (PEAK's TRC files leave the last line unterminated: a TRC's last line is parsed as it is.)
_LINES_END = {"asc", "candump", "python-can csv"}
#: How a binary log starts (a CANedge logger's unfinalised MF4 starts 'UnFinMF ').
_MAGIC = {"blf": (b"LOGG",), "mf4": (b"MDF     ", b"UnFinMF ")}
_LONGEST_LINE = 1 << 16
_KIND_FLAGS = {"CAN_DataFrame": 0, "CAN_ErrorFrame": FLAG_ERROR, "CAN_RemoteFrame": FLAG_REMOTE}


@dataclass(frozen=True)
class LogBlock:
    """Frames of one log channel (as the log names it) and direction (``tx``: sent)."""

    channel: str
    tx: bool
    frames: Frames


@dataclass(frozen=True)
class LogDamage:
    """A part of a log that could not be read: ``reason`` in words, the frames read until then
    (``frames_read``, spanning ``seconds_read`` [s] of the log), the file's bytes left unread
    where known and the frames (or objects) the file's own header says it holds where it says."""

    reason: str
    frames_read: int
    seconds_read: float = 0.0
    unread_bytes: int | None = None
    expected: int | None = None

    def describe(self) -> str:
        """One line."""
        text = f"{self.reason}; {self.frames_read} frames read"
        if self.frames_read:
            text += f" over {self.seconds_read:.3f} s"
        if self.expected is not None:
            text += f" of the {self.expected} the file's header counts"
        if self.unread_bytes:
            text += f", {self.unread_bytes} bytes of the file not read"
        return text


def log_format(path: Path) -> str:
    """The format of a log file, by its suffix (ConfigError if rigdaq reads no such log)."""
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ConfigError(path, "", path.suffix, f"a bus log ending in one of {sorted(FORMATS)}")
    if not path.is_file():
        raise ConfigError(path, "", "missing file", "an existing bus log")
    return fmt


class LogRead:
    """The frames of one log, an iterator of :class:`LogBlock` of at most ``block`` frames;
    ``damage`` lists what could not be read once it is spent.

    A file that is not of its suffix's format (no frame read before the reader fails) raises
    :class:`ConfigError` naming the file, the format and what it should hold. A reader failing
    after some frames, or a file shorter than its own header says, keeps the frames read and
    adds a :class:`LogDamage`: no exception of python-can or asammdf leaves the iterator.
    """

    def __init__(self, path: Path, block: int = 1 << 16) -> None:
        self.path = Path(path)
        self.format = log_format(self.path)
        self.damage: list[LogDamage] = []
        self.frames_read = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        magic = _MAGIC.get(self.format)
        if magic is not None:
            with self.path.open("rb") as f:
                head = f.read(len(magic[0]))
            if head not in magic:
                self.refuse(f"first bytes {head!r}")
        read = _read_mf4 if self.format == "mf4" else _read_python_can
        self._blocks = read(self, block)

    def __iter__(self) -> LogRead:
        return self

    def __next__(self) -> LogBlock:
        block = next(self._blocks)
        self.frames_read += len(block.frames)
        if len(block.frames):
            t = block.frames.t_ns
            lo, hi = int(t.min()), int(t.max())
            self.first_ns = lo if self.first_ns is None else min(lo, self.first_ns)
            self.last_ns = hi if self.last_ns is None else max(hi, self.last_ns)
        return block

    def refuse(self, found: str) -> NoReturn:
        """Raise the ConfigError of a file that is not of its format."""
        raise ConfigError(self.path, "", found, EXPECTED[self.format])

    def failed(self, exc: BaseException, where: str, read: int, **known: Any) -> None:
        """A reader raised ``exc`` at ``where`` having yielded ``read`` frames of its own: a
        refusal if no frame of the file was read yet, else damage (the frames are kept)."""
        what = f"{type(exc).__name__}: {exc}".strip().rstrip(":")
        if self.frames_read + read == 0 and not self.damage:
            self.refuse(f"{what} ({where})")
        self.lost(f"{what} ({where})", read, **known)

    def lost(self, reason: str, read: int, **known: Any) -> None:
        """Record damage met with ``read`` frames yielded but not yet counted."""
        span = 0 if self.first_ns is None else (self.last_ns or 0) - self.first_ns
        self.damage.append(LogDamage(reason, self.frames_read + read, span / 1e9, **known))


def read_log(path: Path, block: int = 1 << 16) -> LogRead:
    """The log's frames in blocks of at most ``block`` frames (see :class:`LogRead`)."""
    return LogRead(path, block)


class _Lines:
    """A text log's lines for python-can's readers: UTF-8 (a line that is not is damage, not a
    guess), ``offset`` where the last line handed out starts, an unterminated last line held back
    in ``cut`` (and not handed out where ``hold_cut``)."""

    def __init__(self, path: Path, hold_cut: bool) -> None:
        self._file = path.open("rb")
        self.name = str(path)
        self.hold_cut = hold_cut
        self.offset = self._next = 0
        self.cut = b""

    def __iter__(self) -> _Lines:
        return self

    def __next__(self) -> str:
        raw = self._file.readline(_LONGEST_LINE)
        if not raw:
            raise StopIteration
        self.offset, self._next = self._next, self._next + len(raw)
        if not raw.endswith(b"\n"):
            if len(raw) == _LONGEST_LINE:
                raise ValueError(f"a line longer than {_LONGEST_LINE} bytes")
            self.cut = raw
            if self.hold_cut:
                raise StopIteration
            return raw.decode("utf-8")
        return raw.decode("utf-8").rstrip("\r\n") + "\n"

    def readline(self) -> str:
        return next(self, "")

    @property
    def closed(self) -> bool:
        return self._file.closed

    def close(self) -> None:
        self._file.close()


def _reader(path: Path, fmt: str, lines: Any) -> Any:
    import can

    if fmt == "blf":
        return can.BLFReader(path)
    if fmt == "asc":  # absolute times from the header's date, not from 0
        return can.ASCReader(lines, relative_timestamp=False)
    readers: dict[str, Any] = {
        "candump": can.CanutilsLogReader, "trc": can.TRCReader, "python-can csv": can.CSVReader,
    }  # fmt: skip
    return readers[fmt](lines)


def _span(log: LogRead, pending: dict[tuple[str, bool], list[Any]]) -> None:
    """Widen ``log``'s time span by the frames read but not yet yielded."""
    t = [int(m.timestamp * 1e9) for msgs in pending.values() for m in msgs]
    if t:
        log.first_ns = min(min(t), log.first_ns if log.first_ns is not None else min(t))
        log.last_ns = max(max(t), log.last_ns if log.last_ns is not None else max(t))


def _read_python_can(log: LogRead, block: int) -> Iterator[LogBlock]:
    pending: dict[tuple[str, bool], list[Any]] = {}
    path, fmt = log.path, log.format
    lines = None if fmt == "blf" else _Lines(path, fmt in _LINES_END)
    size = path.stat().st_size
    reader: Any = None
    waiting = 0  # frames read into pending, not yet yielded
    line_of_last = -1  # where the line of the last frame starts
    skipped = _Skipped()
    try:
        skipped.__enter__()
        reader = _reader(path, fmt, lines)
        for msg in reader:
            if msg.is_error_frame and msg.dlc > len(msg.data):
                msg.dlc = len(msg.data)  # a BLF error frame's DLC field (102 seen) is no length
            if max(msg.dlc, len(msg.data)) > 64 or not math.isfinite(msg.timestamp):
                raise ValueError(f"a frame of DLC {msg.dlc} at {msg.timestamp} s")
            if _short(msg):  # a text line cut in its data bytes: python-can takes what is left
                raise ValueError(f"a frame of DLC {msg.dlc} with {len(msg.data)} data bytes")
            line_of_last = lines.offset if lines is not None else 0
            key = (str(msg.channel), not msg.is_rx)
            msgs = pending.setdefault(key, [])
            msgs.append(msg)
            waiting += 1
            if len(msgs) >= block:
                waiting -= len(msgs)
                yield LogBlock(key[0], key[1], Frames.from_messages(pending.pop(key), width=None))
    except Exception as exc:  # whatever python-can raises: refusal or damage
        if lines is not None:
            where, unread = f"line at byte {lines.offset}", size - lines.offset
        else:
            at = reader.file.tell() if reader is not None and not reader.file.closed else 0
            where, unread = f"near byte {at}", size - at
        _span(log, pending)  # the frames read before the damage are kept
        skipped.report(log, waiting)
        log.failed(exc, where, waiting, unread_bytes=unread, **_blf_count(reader))
    else:
        _span(log, pending)
        skipped.report(log, waiting)
        if lines is not None and lines.cut and (lines.hold_cut or line_of_last != lines.offset):
            log.lost(
                f"the last line is cut (no end of line): {lines.cut[:40]!r}", waiting,
                unread_bytes=len(lines.cut),
            )  # fmt: skip
        elif fmt == "blf":
            _blf_check(log, reader, size, waiting)
    finally:
        skipped.__exit__()
        if reader is not None:
            reader.stop()
        elif lines is not None:
            lines.close()
    if not log.frames_read and not waiting:
        known = "; ".join(d.reason for d in log.damage)
        count = _blf_count(reader).get("expected")
        log.refuse(known or (f"no frame of the {count} objects its header counts" if count
                             else f"no frame in its {size} bytes"))  # fmt: skip
    for (channel, tx), msgs in pending.items():
        yield LogBlock(channel, tx, Frames.from_messages(msgs, width=None))


def _short(msg: Any) -> bool:
    """Whether a data frame has fewer data bytes than its DLC gives."""
    if msg.is_remote_frame or msg.is_error_frame:
        return False
    from can.util import dlc2len

    return len(msg.data) < (dlc2len(msg.dlc) if msg.is_fd else min(msg.dlc, 8))


def _blf_count(reader: Any) -> dict[str, int]:
    count = getattr(reader, "object_count", 0)
    return {"expected": int(count)} if count else {}


def _blf_check(log: LogRead, reader: Any, size: int, waiting: int) -> None:
    """A BLF that python-can read to its end: damage if it is shorter than its header says or
    its last object is incomplete (the file cut short)."""
    header_size = int(getattr(reader, "file_size", 0) or 0)
    tail = len(getattr(reader, "_tail", b"") or b"")
    if header_size > size or tail:
        log.lost(
            f"the file ends early: {size} bytes of the {header_size} its header gives"
            + (f", an object of {tail} bytes incomplete" if tail else ""),
            waiting, unread_bytes=max(0, header_size - size) or None, **_blf_count(reader),
        )  # fmt: skip


class _Skipped(logging.Handler):
    """The log records of python-can's and asammdf's readers while a log is read: kept from
    stderr (a root handler, as ``--debug`` sets, still gets them), and python-can's reports of
    a line or object it skipped counted (``skipped``, ``first``)."""

    NAMES = ("can.io", "asammdf")

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.skipped = 0
        self.first = ""
        self.saved: dict[str, list[logging.Handler]] = {}

    def emit(self, record: logging.LogRecord) -> None:
        if record.name.startswith("can.io") and not record.name.endswith(".asc"):
            self.skipped += 1  # TRC: "Failed to parse message"; BLF: an unknown object
            self.first = self.first or record.getMessage()[:80]

    def __enter__(self) -> _Skipped:
        for name in self.NAMES:  # asammdf has a stderr handler of its own: set aside meanwhile
            logger = logging.getLogger(name)
            self.saved[name], logger.handlers = logger.handlers, [self]
        return self

    def __exit__(self, *exc: object) -> None:
        for name, handlers in self.saved.items():
            logging.getLogger(name).handlers = handlers

    def report(self, log: LogRead, read: int) -> None:
        """Add the lines skipped to ``log``'s damage."""
        if self.skipped:
            log.lost(f"{self.skipped} lines or objects python-can skipped ({self.first})", read)


def _unfinished_check(log: LogRead, groups: list[Any]) -> None:
    """Damage if an unfinalised MF4 (a CANedge's: its records run to the end of the file and
    no header counts them) holds bytes after the last record asammdf sorted (a record damaged
    or cut; asammdf stops there)."""
    with log.path.open("rb") as f:
        if f.read(8) != b"UnFinMF ":
            return
    addresses = {int(g.data_group.data_block_addr) for g in groups} - {0}
    if len(addresses) != 1:
        return
    used = 0
    for g in groups:
        cg, id_len = g.channel_group, int(g.data_group.record_id_len)
        used += int(cg.cycles_nr) * (
            id_len + int(cg.samples_byte_nr) + int(cg.invalidation_bytes_nr)
        )
        for info in (b for sd in (g.signal_data or []) if sd for b in sd):
            used += int(cg.cycles_nr) * id_len + int(info.original_size)
    unread = log.path.stat().st_size - addresses.pop() - 24 - used  # 24: the DT block header
    if unread > 0:
        log.lost("the unfinalised MF4's records stop before the end of the file", 0,
                 unread_bytes=unread)  # fmt: skip


@contextmanager
def _quiet_mdf_del() -> Iterator[None]:
    """asammdf's MDF4 that failed to open raises in its ``__del__`` (Python prints that as an
    "Exception ignored" traceback): those are dropped while the file is opened."""
    hook = sys.unraisablehook

    def drop_mdf(unraisable: Any) -> None:
        if "MDF4" not in repr(unraisable.object):
            hook(unraisable)

    sys.unraisablehook = drop_mdf
    try:
        yield
    finally:
        sys.unraisablehook = hook


def _read_mf4(log: LogRead, block: int) -> Iterator[LogBlock]:
    from asammdf import MDF
    from asammdf.blocks import v4_constants as v4c

    refused = None
    with _Skipped(), _quiet_mdf_del():
        try:
            mdf = MDF(log.path)
            start = int(mdf.header.abs_time)
            groups: list[Any] = list(mdf.groups)
        except Exception as exc:  # asammdf's MdfException is a bare Exception
            refused = f"{type(exc).__name__}: {exc}"
        if refused is not None:
            gc.collect()  # the half-opened MDF4 goes now, its __del__ still quiet
    if refused is not None:
        log.refuse(refused)
    quiet = _Skipped().__enter__()  # asammdf's log records of damaged blocks
    try:
        bus = [
            (i, g) for i, g in enumerate(groups)
            if g.channel_group.flags & v4c.FLAG_CG_BUS_EVENT
            and _KIND_FLAGS.keys() & {c.name for c in g.channels}
        ]  # fmt: skip
        if not bus:
            log.refuse(f"no CAN bus logging channel group among its {len(groups)}")
        for index, group in bus:
            cycles = int(group.channel_group.cycles_nr)
            names = {c.name for c in group.channels}
            for kind in (k for k in _KIND_FLAGS if k in names):
                got = 0
                try:
                    good, bad = _vlsd_intact(mdf, index, group)
                    for lo in range(0, good, block):
                        count = min(block, good - lo)
                        sig = mdf.get(kind, index, record_offset=lo, record_count=count, raw=True)
                        blocks = list(_mf4_blocks(kind, sig, start))
                        n = sum(len(b.frames) for b in blocks)
                        got += n
                        yield from blocks
                        if n < count:
                            break
                except Exception as exc:  # this group is damaged; the others may be intact
                    bad = f"{type(exc).__name__}: {exc}"
                if got < cycles:
                    log.lost(f"channel group {index} ({kind}): {got} of its {cycles} records read"
                             + (f" ({bad})" if bad else ""), 0)  # fmt: skip
        _unfinished_check(log, groups)
    finally:
        quiet.__exit__()
        mdf.close()
    if not log.frames_read and log.damage:
        log.refuse("; ".join(d.reason for d in log.damage))


def _vlsd_intact(mdf: Any, index: int, group: Any) -> tuple[int, str]:
    """How many of a channel group's first records have their variable-length data (a
    CANedge's ``DataBytes``) inside the data, and what is wrong with the next ("" if none).

    asammdf's C extension reads those offsets unchecked (a damaged one is a segmentation fault),
    so they are checked here first and the checked longest record handed to asammdf's cache.
    """
    from asammdf.blocks import v4_constants as v4c

    inner = getattr(mdf, "_mdf", mdf)
    good, reason = int(group.channel_group.cycles_nr), ""
    for ci, ch in enumerate(group.channels):
        if ch.channel_type != v4c.CHANNEL_TYPE_VLSD:
            continue
        offsets, *_ = inner._get_scalar(
            ch, group, index, ci, group.channel_dependencies[ci], raster=None, data=None,
            ignore_invalidation_bits=True, record_offset=0, record_count=None,
            master_is_required=False, skip_vlsd=True,
        )  # fmt: skip
        data = np.frombuffer(inner._load_signal_data(group, ci), np.uint8)
        offs = np.asarray(offsets).astype(np.uint64).astype(np.int64)[:good]
        inside = (offs >= 0) & (offs + 4 <= len(data))
        inside &= np.concatenate([[True], np.diff(offs) >= 0])
        head = np.where(inside, offs, 0)[:, None] + np.arange(4)
        sizes = np.zeros(len(offs), np.int64)
        if len(data) >= 4:
            sizes = data[np.minimum(head, len(data) - 1)].copy().view("<u4")[:, 0].astype(np.int64)
        inside &= offs + 4 + sizes <= len(data)
        ok = int(np.argmin(inside)) if not inside.all() else len(offs)
        if ok < good:
            good, reason = ok, f"{ch.name} of record {ok} lies outside its {len(data)} bytes"
        if ok:
            inner.vlsd_max_length[(index, ch.name)] = int(np.max(sizes[:ok]))
    return good, reason


def _field(samples: Any, kind: str, name: str, default: int = 0) -> np.ndarray:
    key = f"{kind}.{name}"
    if key not in (samples.dtype.names or ()):
        return np.full(samples.shape[0], default, np.int64)
    values = np.asarray(samples[key])
    if values.dtype.kind == "S":  # Dir as text ("Tx"/"Rx") in some loggers' files
        return (np.char.lower(values.astype("S2")) == b"tx").astype(np.int64)
    return values.astype(np.int64)


def _mf4_blocks(kind: str, sig: Any, start: int) -> Iterator[LogBlock]:
    s = sig.samples
    n = s.shape[0]
    length = _field(s, kind, "DataLength", -1)
    if (length < 0).all():
        length = _field(s, kind, "DLC")
    flags = np.full(n, _KIND_FLAGS[kind], np.int64)
    for name, bit in (("IDE", FLAG_EXTENDED), ("EDL", FLAG_FD), ("BRS", FLAG_BRS),
                      ("ESI", FLAG_ESI)):  # fmt: skip
        flags |= (_field(s, kind, name) != 0) * bit
    if f"{kind}.DataBytes" in (s.dtype.names or ()):
        raw = np.asarray(s[f"{kind}.DataBytes"], np.uint8).reshape(n, -1)
    else:
        raw = np.zeros((n, 0), np.uint8)
    width = 64 if raw.shape[1] > 8 or (flags & FLAG_FD).any() else 8
    data = np.zeros((n, width), np.uint8)
    data[:, : min(width, raw.shape[1])] = raw[:, :width]
    ident = _field(s, kind, "ID") & 0x1FFFFFFF
    t_ns = start + np.rint(np.asarray(sig.timestamps, np.float64) * 1e9).astype(np.int64)
    bus = _field(s, kind, "BusChannel")
    tx = _field(s, kind, "Dir")
    for b, d in np.unique(np.column_stack([bus, tx]), axis=0).tolist():
        sel = np.flatnonzero((bus == b) & (tx == d))
        frames = Frames(
            t_ns[sel],
            ident[sel].astype(np.uint32),
            flags[sel].astype(np.uint8),
            np.minimum(length[sel], width).astype(np.uint8),
            data[sel],
        )
        yield LogBlock(str(b), bool(d), frames)
