"""The work of one campaign task, run on a Dask worker: reprocess or refit one run.

An expected failure of one run (a damaged recording, an invalid calibration, a fit that cannot
start: any RigdaqError) comes back as a TaskResult with ``error`` set, reported in one line;
anything else is a bug, raised on the worker with its traceback.

A task gets its run directory as a path or an fsspec URL. On a local or mounted file system
(NFS, SMB) the task works in the directory itself. On another store (``s3://``, ``gs://``,
...) it copies the run directory to a temporary one (the MCAP and HDF5 readers seek in local
files), works there, and uploads only the files it wrote, refusing a name that exists. Each
task returns the run's new catalog entry, read on the worker beside the files it wrote, so
the client only writes it to the catalog (one writer, even for SQLite).
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import fsspec
from fsspec.implementations.local import LocalFileSystem

from rigdaq.catalog.entries import RunEntry, run_entry
from rigdaq.errors import RecordingError, RigdaqError

__all__ = ["RunAccess", "TaskResult", "fit_task", "process_task", "run_access"]


@dataclass(frozen=True)
class TaskResult:
    """What one task did: the files it wrote, a one-line summary and the run's new catalog
    entry; or
    the one-line error that stopped it."""

    run_id: str
    wrote: tuple[str, ...] = ()
    summary: str = ""
    entry: RunEntry | None = None
    error: str = ""


@dataclass(frozen=True)
class RunAccess:
    """A run directory as a task sees it: ``local`` to read and write, and (for a store) the
    file system and path to upload new files to."""

    url: str
    local: Path
    fs: Any = None
    remote: str = ""

    def publish(self, files: tuple[Path, ...]) -> tuple[str, ...]:
        """Upload new files written under ``local`` (a store); their names in the run.

        Raises
        ------
        RecordingError
            A file of that name exists in the store: a finished file is never replaced.
        """
        names = tuple(f.relative_to(self.local).as_posix() for f in files)
        if self.fs is None:
            return names
        for f, name in zip(files, names, strict=True):
            target = f"{self.remote}/{name}"
            if self.fs.exists(target):
                raise RecordingError(f"{self.url}/{name} exists: a finished file is never replaced")
            self.fs.makedirs(str(PurePosixPath(target).parent), exist_ok=True)
            self.fs.put_file(str(f), target)
        return names

    def entry(self) -> RunEntry:
        """The run's catalog entry, named by its URL when read from a copy."""
        entry = run_entry(self.local)
        return entry if self.fs is None else dataclasses.replace(entry, location=self.url)


@contextmanager
def run_access(url: str) -> Iterator[RunAccess]:
    """The run directory at ``url``, local or copied from its store for the ``with`` block.

    Raises
    ------
    RecordingError
        No such directory.
    """
    fs, path = fsspec.core.url_to_fs(url)
    if not fs.isdir(path):
        raise RecordingError(f"{url}: no such run directory")
    if isinstance(fs, LocalFileSystem):
        yield RunAccess(url, Path(path))
        return
    path = path.rstrip("/")
    with tempfile.TemporaryDirectory(prefix="rigdaq-run-") as tmp:
        local = Path(tmp) / PurePosixPath(path).name
        fs.get(path + "/", str(local), recursive=True)
        yield RunAccess(url.rstrip("/"), local, fs, path)


def _failed(run: str, exc: RigdaqError) -> TaskResult:
    return TaskResult(PurePosixPath(run.rstrip("/")).name, error=f"{type(exc).__name__}: {exc}")


def process_task(run: str, calibration_dir: str | None) -> TaskResult:
    """``rigdaq process RUN [--calibration DIR]`` as a task: a new processed file beside the
    old ones (``process_run`` never replaces one)."""
    from rigdaq.record.process import process_run

    try:
        with run_access(run) as ra:
            res = process_run(ra.local, calibration_dir)
            (name,) = ra.publish((res.path,))
            entry = ra.entry()
    except RigdaqError as exc:
        return _failed(run, exc)
    lost = res.link_health.get("frames_lost", 0)
    return TaskResult(
        ra.local.name,
        (name,),
        f"wrote {name}: {res.rows} samples, {lost} frames lost",
        entry,
    )


def fit_task(run: str, model: str, bootstrap: int) -> TaskResult:
    """``rigdaq fit`` of the run's current processing as a task (``analysis/fit-<model>*``)."""
    from rigdaq.report.fit_report import fit_run, write_fit

    try:
        with run_access(run) as ra:
            current = run_entry(ra.local).current.path
            if not current.endswith(".h5"):
                raise RecordingError(f"{run}: no HDF5 run file; derive it with `rigdaq process`")
            fit = fit_run(ra.local / current, model, bootstrap=bootstrap)
            names = ra.publish(write_fit(fit, ra.local / "analysis"))
            entry = ra.entry()
    except RigdaqError as exc:
        return _failed(run, exc)
    k = fit.fit.params.get("k")
    stiff = f", k = {k / 1e3:.4g} kN/m" if k is not None else ""
    return TaskResult(
        ra.local.name,
        names,
        f"fitted {model} to {current}{stiff}, rms {fit.fit.rms:.4g} N",
        entry,
    )
