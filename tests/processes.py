"""Processes a test starts, ended when the test ends, passed or failed.

A test that fails while a child process runs keeps that process (and its pipes) alive in the
failure's traceback until pytest drops it, at the start of the *next* test's call: the child's
``ResourceWarning`` ("subprocess ... is still running", "unclosed file") then fails that next
test instead (``filterwarnings = error``). So every process a test starts goes through
:func:`start`, which remembers it until :func:`end` has reaped it and closed its pipes; the
``spawn`` fixture and the context managers here call :func:`end` in their finalizers, and
tests/conftest.py ends whatever a test left behind (and fails a test that passed but left one).

Nothing here imports rigdaq: tests/conftest.py loads it for every test.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from collections.abc import Iterator, Sequence
from typing import Any

_live: dict[int, tuple[subprocess.Popen[Any], bool]] = {}
"""The processes started by :func:`start` and not yet ended: id -> (process, own group)."""


def start(argv: Sequence[str], **popen: Any) -> subprocess.Popen[Any]:
    """``subprocess.Popen(argv, **popen)``, remembered until :func:`end` (see module)."""
    proc: subprocess.Popen[Any] = subprocess.Popen(list(argv), **popen)
    _live[id(proc)] = (proc, bool(popen.get("start_new_session")))
    return proc


def reap(proc: subprocess.Popen[Any], grace: float = 10.0) -> int:
    """Stop ``proc`` unless it has ended: SIGTERM, then SIGKILL after ``grace`` [s]; its whole
    session too, where it has one of its own. Returns its exit status; its pipes stay open (a
    thread reading them gets the rest of its output): :func:`end` closes them."""
    group = _live.get(id(proc), (proc, False))[1]
    try:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(grace)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    finally:
        if group:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)  # what it started (emulator, sender)
    return proc.returncode


def end(proc: subprocess.Popen[Any], grace: float = 10.0) -> int:
    """:func:`reap` ``proc``, close its pipes and forget it; its exit status. Safe to repeat."""
    try:
        return reap(proc, grace)
    finally:
        _live.pop(id(proc), None)
        for pipe in (proc.stdin, proc.stdout, proc.stderr):
            if pipe is not None:
                with contextlib.suppress(OSError):
                    pipe.close()


@contextlib.contextmanager
def running(
    argv: Sequence[str], grace: float = 10.0, **popen: Any
) -> Iterator[subprocess.Popen[Any]]:
    """:func:`start` as a context manager: the process is ended (:func:`end`) on the way out."""
    proc = start(argv, **popen)
    try:
        yield proc
    finally:
        end(proc, grace)


def left_running() -> list[str]:
    """End every process started by :func:`start` and not ended yet; their command lines."""
    left = []
    for proc, _ in list(_live.values()):
        args = proc.args
        left.append(" ".join(map(str, args)) if isinstance(args, list) else str(args))
        end(proc, grace=2.0)
    return left
