"""What the commands write to the terminal besides their results: progress lines on stderr,
and the run's one redrawn progress line (a subscriber of the runner)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

from rigdaq.sequence.records import Document, Progress, Subscriber


def stderr_progress(command: str) -> Callable[[str], None]:
    """A progress callback writing ``rigdaq COMMAND: message`` lines to stderr."""

    def show(message: str) -> None:
        print(f"rigdaq {command}: {message}", file=sys.stderr, flush=True)

    return show


class ProgressLine(Subscriber):
    """The terminal view, a subscriber of the runner: step, time left and limit state, one
    redrawn line on a terminal, a line per step (and every 10 s) otherwise."""

    def __init__(self, out: TextIO) -> None:
        self.out, self.tty = out, out.isatty()
        self._step = -1
        self._last = 0.0

    def document(self, doc: Document) -> None:
        if isinstance(doc, Progress):
            self.show(doc)

    def show(self, p: Progress) -> None:
        """Draw ``p`` (at most every 0.2 s on a terminal)."""
        now = time.monotonic()
        new_step = p.step.index != self._step
        if not self.tty and not new_step and now - self._last < 10.0:
            return
        if self.tty and not new_step and now - self._last < 0.2:
            return
        self._step, self._last = p.step.index, now
        left = max(0.0, p.run_duration - p.run_time)
        text = (
            f"step {p.step.index + 1}/{p.steps} {p.step.label:<28} "
            f"{p.step_time:6.1f}/{p.step.duration:6.1f} s  run left {left:6.1f} s  "
            f"limits {p.action.name.lower()}" + (f" ({p.reason})" if p.reason != "none" else "")
        )
        self.out.write(("\r\x1b[2K" + text) if self.tty else text + "\n")
        self.out.flush()

    def end(self) -> None:
        if self.tty:
            self.out.write("\n")
