"""The work of one campaign task, run on a Dask worker: reprocess or refit one run.

A task gets its run directory as an fsspec URL or path; it must resolve to a local (or
mounted: NFS, SMB) directory, because the MCAP and HDF5 readers seek in files. Each task
returns the run's new catalog record, read on the worker beside the files it wrote, so the
client only writes it to the catalog (one writer, even for SQLite).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import fsspec
from fsspec.implementations.local import LocalFileSystem

from rigdaq.catalog.records import RunRecord, run_record
from rigdaq.errors import CampaignError, RecordingError

__all__ = ["TaskResult", "fit_task", "local_run_dir", "process_task"]


@dataclass(frozen=True)
class TaskResult:
    """What one task did: the files it wrote, a one-line summary and the run's new record."""

    run_id: str
    wrote: tuple[str, ...]
    summary: str
    record: RunRecord


def local_run_dir(url: str) -> Path:
    """The local directory of a run URL (``file://``, a plain path, or a mounted store).

    Raises
    ------
    CampaignError
        The URL names a store that is not a local file system (object stores are refused:
        the readers need seekable local files).
    """
    fs, path = fsspec.core.url_to_fs(url)
    if not isinstance(fs, LocalFileSystem):
        raise CampaignError(
            f"{url}: a {fs.protocol!r} store; a campaign needs the run directories on a local "
            "or mounted file system"
        )
    if not fs.isdir(path):
        raise RecordingError(f"{url}: no such run directory")
    return Path(path)


def process_task(run: str, calibration_dir: str | None) -> TaskResult:
    """``rigdaq process RUN [--calibration DIR]`` as a task: a new processed file beside the
    old ones (``process_run`` never replaces one)."""
    from rigdaq.record.process import process_run

    rd = local_run_dir(run)
    res = process_run(rd, calibration_dir)
    lost = res.link_health.get("frames_lost", 0)
    return TaskResult(
        rd.name,
        (str(res.path),),
        f"wrote {res.path.relative_to(rd)}: {res.rows} samples, {lost} frames lost",
        run_record(rd),
    )


def fit_task(run: str, model: str, bootstrap: int) -> TaskResult:
    """``rigdaq fit`` of the run's current processing as a task (``analysis/fit-<model>*``)."""
    from rigdaq.report.fit_report import fit_run, write_fit

    rd = local_run_dir(run)
    current = run_record(rd).current.path
    if not current.endswith(".h5"):
        raise RecordingError(f"{rd}: no HDF5 run file; derive it with `rigdaq process {rd}`")
    fit = fit_run(rd / current, model, bootstrap=bootstrap)
    paths = write_fit(fit, rd / "analysis")
    k = fit.fit.params.get("k")
    stiff = f", k = {k / 1e3:.4g} kN/m" if k is not None else ""
    return TaskResult(
        rd.name,
        tuple(str(p) for p in paths),
        f"fitted {model} to {current}{stiff}, rms {fit.fit.rms:.4g} N",
        run_record(rd),
    )
