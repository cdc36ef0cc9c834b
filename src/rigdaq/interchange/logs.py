"""Bus logs of other loggers read as rigdaq frame blocks: BLF, ASC, candump ``-l`` and MF4.

BLF (Vector), ASC (Vector, text), can-utils ``.log`` (``candump -l``), TRC and python-can's CSV
go through python-can's readers; MF4 bus logging (``CAN_DataFrame``, ``CAN_ErrorFrame`` and
``CAN_RemoteFrame`` channel groups, as CANape, asammdf, python-can's ``MF4Writer`` and
``rigdaq export`` write them) is read with asammdf (:mod:`rigdaq.interchange.mf4_log`). Each
block (:mod:`rigdaq.interchange.log_blocks`) is the frames of one log channel and direction, in
the log's order.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NoReturn

from rigdaq.canmodel.frames import Frames
from rigdaq.errors import ConfigError
from rigdaq.interchange.log_blocks import LogBlock, LogDamage, Skipped
from rigdaq.interchange.mf4_log import read_mf4

__all__ = ["FORMATS", "LogRead", "log_format", "read_log"]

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
        read = read_mf4 if self.format == "mf4" else _read_python_can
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
    skipped = Skipped()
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
