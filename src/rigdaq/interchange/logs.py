"""Bus logs of other loggers read as rigdaq frame blocks: BLF, ASC, candump ``-l`` and MF4.

BLF (Vector), ASC (Vector, text), can-utils ``.log`` (``candump -l``), TRC and python-can's CSV
go through python-can's readers; MF4 bus logging (``CAN_DataFrame``, ``CAN_ErrorFrame`` and
``CAN_RemoteFrame`` channel groups, as CANape, asammdf, python-can's ``MF4Writer`` and
``rigdaq export`` write them) is read with asammdf, one channel group at a time, vectorised.
Each block is the frames of one log channel and direction, in the log's order.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rigdaq.bus.frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    Frames,
)
from rigdaq.errors import ConfigError

__all__ = ["FORMATS", "LogBlock", "log_format", "read_log"]

#: File suffix -> format name.
FORMATS = {
    ".blf": "blf",
    ".asc": "asc",
    ".log": "candump",
    ".trc": "trc",
    ".csv": "python-can csv",
    ".mf4": "mf4",
}
_KIND_FLAGS = {"CAN_DataFrame": 0, "CAN_ErrorFrame": FLAG_ERROR, "CAN_RemoteFrame": FLAG_REMOTE}


@dataclass(frozen=True)
class LogBlock:
    """Frames of one log channel (as the log names it) and direction (``tx``: sent)."""

    channel: str
    tx: bool
    frames: Frames


def log_format(path: Path) -> str:
    """The format of a log file, by its suffix (ConfigError if rigdaq reads no such log)."""
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ConfigError(path, "", path.suffix, f"a bus log ending in one of {sorted(FORMATS)}")
    if not path.is_file():
        raise ConfigError(path, "", "missing file", "an existing bus log")
    return fmt


def read_log(path: Path, block: int = 1 << 16) -> Iterator[LogBlock]:
    """The log's frames in blocks of at most ``block`` frames."""
    if log_format(path) == "mf4":
        yield from _read_mf4(path, block)
    else:
        yield from _read_python_can(path, block)


def _reader(path: Path) -> Any:
    import can

    if path.suffix.lower() == ".asc":  # absolute times from the header's date, not from 0
        return can.ASCReader(path, relative_timestamp=False)
    return can.LogReader(path)


def _read_python_can(path: Path, block: int) -> Iterator[LogBlock]:
    pending: dict[tuple[str, bool], list[Any]] = {}
    reader = _reader(path)
    try:
        for msg in reader:
            key = (str(msg.channel), not msg.is_rx)
            msgs = pending.setdefault(key, [])
            msgs.append(msg)
            if len(msgs) >= block:
                yield LogBlock(key[0], key[1], Frames.from_messages(pending.pop(key), width=None))
    finally:
        reader.stop()
    for (channel, tx), msgs in pending.items():
        yield LogBlock(channel, tx, Frames.from_messages(msgs, width=None))


def _read_mf4(path: Path, block: int) -> Iterator[LogBlock]:
    from asammdf import MDF
    from asammdf.blocks import v4_constants as v4c

    mdf = MDF(path)
    try:
        start = int(mdf.header.abs_time)
        groups: list[Any] = list(mdf.groups)
        for index, group in enumerate(groups):
            cg = group.channel_group
            names = {c.name for c in group.channels}
            if not cg.flags & v4c.FLAG_CG_BUS_EVENT or cg.cycles_nr == 0:
                continue
            for kind in _KIND_FLAGS:
                if kind in names:
                    for lo in range(0, int(cg.cycles_nr), block):
                        sig = mdf.get(kind, index, record_offset=lo, record_count=block, raw=True)
                        yield from _mf4_blocks(kind, sig, start)
    finally:
        mdf.close()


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
