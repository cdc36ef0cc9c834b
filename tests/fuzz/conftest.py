"""Shared pieces of the fuzz suites: a wall-clock guard that turns a hang into a failure."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


class Hang(Exception):
    """An input took longer than its budget: a hang, as far as the suite is concerned."""


@contextmanager
def no_hang(seconds: float) -> Iterator[None]:
    """Raise Hang if the block runs longer than ``seconds`` (SIGALRM; main thread only)."""

    def alarm(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"no result after {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
