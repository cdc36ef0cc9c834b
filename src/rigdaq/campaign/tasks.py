"""The work of one campaign task, run on a Dask worker: reprocess or refit one run.

An expected failure of one run (a damaged recording, an invalid calibration, a fit that cannot
start: any RigdaqError) comes back as a TaskResult with ``error`` set, reported in one line;
anything else is a bug, raised on the worker with its traceback.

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
from rigdaq.errors import CampaignError, RecordingError, RigdaqError

__all__ = ["TaskResult", "fit_task", "local_run_dir", "process_task"]


@dataclass(frozen=True)
class TaskResult:
    """What one task did: the files it wrote, a one-line summary and the run's new record; or
    the one-line error that stopped it."""

    run_id: str
    wrote: tuple[str, ...] = ()
    summary: str = ""
    record: RunRecord | None = None
    error: str = ""


def _failed(run: str, exc: RigdaqError) -> TaskResult:
    return TaskResult(Path(run).name, error=f"{type(exc).__name__}: {exc}")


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

    try:
        rd = local_run_dir(run)
        res = process_run(rd, calibration_dir)
        record = run_record(rd)
    except RigdaqError as exc:
        return _failed(run, exc)
    lost = res.link_health.get("frames_lost", 0)
    return TaskResult(
        rd.name,
        (str(res.path),),
        f"wrote {res.path.relative_to(rd)}: {res.rows} samples, {lost} frames lost",
        record,
    )


def fit_task(run: str, model: str, bootstrap: int) -> TaskResult:
    """``rigdaq fit`` of the run's current processing as a task (``analysis/fit-<model>*``)."""
    from rigdaq.report.fit_report import fit_run, write_fit

    try:
        rd = local_run_dir(run)
        current = run_record(rd).current.path
        if not current.endswith(".h5"):
            raise RecordingError(f"{rd}: no HDF5 run file; derive it with `rigdaq process {rd}`")
        fit = fit_run(rd / current, model, bootstrap=bootstrap)
        paths = write_fit(fit, rd / "analysis")
        record = run_record(rd)
    except RigdaqError as exc:
        return _failed(run, exc)
    k = fit.fit.params.get("k")
    stiff = f", k = {k / 1e3:.4g} kN/m" if k is not None else ""
    return TaskResult(
        rd.name,
        tuple(str(p) for p in paths),
        f"fitted {model} to {current}{stiff}, rms {fit.fit.rms:.4g} N",
        record,
    )
