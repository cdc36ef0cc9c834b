"""Export files are written under ``<name>.partial`` and renamed at the end, never replacing one."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rigdaq.errors import RecordingError
from rigdaq.record.run import PARTIAL, finish_file

__all__ = ["new_file"]


@contextmanager
def new_file(target: Path) -> Iterator[Path]:
    """The partial path to write ``target`` to; renamed to ``target`` when the block ends.

    Raises
    ------
    RecordingError
        ``target`` (or its partial file) exists, or the directory cannot be made.
    """
    partial = target.with_name(target.name + PARTIAL)
    for p in (target, partial):
        if p.exists():
            raise RecordingError(f"{p} exists: an export never replaces a file")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f"cannot create {target.parent}: {exc.strerror}") from exc
    try:
        yield partial
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    finish_file(partial)
