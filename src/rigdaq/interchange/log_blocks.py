"""What reading a bus log yields (:mod:`rigdaq.interchange.logs`): blocks of frames, the damage
met, and the log records of python-can's and asammdf's readers kept off stderr meanwhile."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn, Protocol

from rigdaq.canmodel.frames import Frames

__all__ = ["LogBlock", "LogDamage", "Reading", "Skipped"]


class Reading(Protocol):
    """What a format's reader is given of the read it serves
    (:class:`rigdaq.interchange.logs.LogRead`): the file, its damage so far, and the calls
    that refuse the file or record damage."""

    path: Path
    damage: list[LogDamage]
    frames_read: int

    def refuse(self, found: str) -> NoReturn: ...

    def lost(self, reason: str, read: int, **known: Any) -> None: ...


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


class Skipped(logging.Handler):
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

    def __enter__(self) -> Skipped:
        for name in self.NAMES:  # asammdf has a stderr handler of its own: set aside meanwhile
            logger = logging.getLogger(name)
            self.saved[name], logger.handlers = logger.handlers, [self]
        return self

    def __exit__(self, *exc: object) -> None:
        for name, handlers in self.saved.items():
            logging.getLogger(name).handlers = handlers

    def report(self, log: Reading, read: int) -> None:
        """Add the lines skipped to ``log``'s damage."""
        if self.skipped:
            log.lost(f"{self.skipped} lines or objects python-can skipped ({self.first})", read)
