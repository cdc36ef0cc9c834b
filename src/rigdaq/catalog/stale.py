"""Stale runs: those whose current processing used a calibration that has since changed.

A run's calibration of a cell is stale when the calibration file it was read from (or
``<DIR>/<CELL>.yaml`` with a calibration directory given) now has another sha256 than the
one recorded with the run's current processing. A file that is gone is reported, not counted
as a change: nothing can say what replaced it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rigdaq.catalog.db import CatalogRun
from rigdaq.catalog.entries import FileEntry
from rigdaq.config._reader import file_hash
from rigdaq.config.calibration import CellCalibration, load_calibration
from rigdaq.errors import CatalogError
from rigdaq.record.metadata import plain_name

__all__ = ["Change", "StaleRun", "find_stale", "reference_file"]


@dataclass(frozen=True)
class Change:
    """One cell whose calibration file changed: what the run used and what is there now."""

    cell: str
    used: FileEntry
    now: CellCalibration


@dataclass(frozen=True)
class StaleRun:
    """A run to reprocess, its changed cells and the calibration directory to use."""

    run: CatalogRun
    changes: tuple[Change, ...]
    calibration_dir: Path


def reference_file(used: FileEntry, calibration_dir: Path | None) -> Path:
    """Where today's calibration of ``used.name`` is (a plain name: never outside the DIR)."""
    if calibration_dir is not None:
        name = plain_name(used.name, source="the run catalog", key="calibration cell")
        return calibration_dir / f"{name}.yaml"
    return Path(used.path).resolve()


class _Files:
    """Today's calibration files, each hashed and read once."""

    def __init__(self) -> None:
        self.hashes: dict[Path, str | None] = {}
        self.cals: dict[Path, CellCalibration] = {}

    def hash(self, path: Path) -> str | None:
        if path not in self.hashes:
            self.hashes[path] = file_hash(path) if path.is_file() else None
        return self.hashes[path]

    def load(self, path: Path) -> CellCalibration:
        if path not in self.cals:
            self.cals[path] = load_calibration(path)
        return self.cals[path]


def find_stale(
    runs: list[CatalogRun], calibration_dir: str | Path | None = None
) -> tuple[list[StaleRun], list[str]]:
    """The stale runs among ``runs`` and one note per calibration file that is gone.

    Raises
    ------
    ConfigError
        A changed calibration file is not a valid calibration (it cannot be used either).
    """
    base = Path(calibration_dir).resolve() if calibration_dir else None
    files = _Files()
    stale, missing = [], []
    for run in runs:
        changes = []
        dirs = set()
        for cell, used in sorted(run.calibrations.items()):
            ref = reference_file(used, base)
            dirs.add(ref.parent)
            now = files.hash(ref)
            if now is None:
                missing.append(f"{run.id}: {cell}: {ref} is gone")
            elif now != used.sha256:
                changes.append(Change(cell, used, files.load(ref)))
        if changes:
            stale.append(StaleRun(run, tuple(changes), base or _one_dir(run, dirs)))
    return stale, missing


def _one_dir(run: CatalogRun, dirs: set[Path]) -> Path:
    if len(dirs) != 1:
        raise CatalogError(
            f"run {run.id}: its calibrations came from {len(dirs)} directories "
            f"({', '.join(sorted(map(str, dirs)))}); give one with --calibration DIR"
        )
    return dirs.pop()
