"""Output names of run analyses: never overwrite, unless asked to; the progress callback type."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from rigdaq.errors import RecordingError

__all__ = ["Progress", "free_stem", "write_text"]

Progress = Callable[[str], None]
"""Told each step of a long analysis in words (the commands print it on stderr)."""


def free_stem(directory: Path, stem: str, suffixes: Sequence[str], force: bool = False) -> str:
    """``stem``, or ``stem-1``, ``stem-2``... : the first for which no ``stem+suffix`` exists.

    With ``force`` the plain ``stem`` is returned and its files will be replaced.
    """
    if force:
        return stem
    for k in range(1000):
        name = stem if k == 0 else f"{stem}-{k}"
        if not any((directory / f"{name}{s}").exists() for s in suffixes):
            return name
    raise RecordingError(f"{directory}: no free name for {stem} after 1000 tries")


def write_text(path: Path, text: str, force: bool = False) -> Path:
    """Write a text file; refuse to replace an existing one unless ``force``."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w" if force else "x", encoding="utf-8") as f:
            f.write(text)
    except FileExistsError:
        raise RecordingError(f"{path} exists: use --force to replace it") from None
    except OSError as exc:
        raise RecordingError(f"cannot write {path}: {exc.strerror}") from exc
    return path
