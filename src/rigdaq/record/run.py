"""Run directories under ``recordings/``: unique ids, ``*.partial`` files, listing, summaries.

A run is one directory ``<root>/<run id>/`` created with ``mkdir`` (atomic: it fails if the
name exists, so two runs never share one, even started in the same second by two processes).
Its files are written as ``run.mcap.partial`` / ``run.h5.partial`` and renamed to
``run.mcap`` / ``run.h5`` once finished; a rename never replaces an existing file.

Run id: ``YYYYMMDD-HHMMSS-xxxxxx`` (UTC start time, six random hex digits).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rigdaq.errors import RecordingError

__all__ = [
    "HDF5_NAME",
    "MCAP_NAME",
    "PARTIAL",
    "RunDir",
    "RunInfo",
    "finish_file",
    "list_runs",
    "new_run",
    "open_run",
    "run_info",
]

MCAP_NAME = "run.mcap"
HDF5_NAME = "run.h5"
PARTIAL = ".partial"
REPORT_NAME = "recovery.json"


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@dataclass(frozen=True)
class RunDir:
    """One run's directory and the paths of its files."""

    path: Path

    @property
    def id(self) -> str:
        """The run id (the directory name)."""
        return self.path.name

    @property
    def mcap(self) -> Path:
        """The finished MCAP."""
        return self.path / MCAP_NAME

    @property
    def mcap_partial(self) -> Path:
        """The MCAP while it is written (or after a crash)."""
        return self.path / (MCAP_NAME + PARTIAL)

    @property
    def hdf5(self) -> Path:
        """The finished HDF5 run file."""
        return self.path / HDF5_NAME

    @property
    def hdf5_partial(self) -> Path:
        """The HDF5 run file while it is written."""
        return self.path / (HDF5_NAME + PARTIAL)

    @property
    def source_mcap(self) -> Path:
        """The MCAP to read: the finished one, else the partial one."""
        return self.mcap if self.mcap.exists() else self.mcap_partial


def new_run(root: str | Path = "recordings", *, now: dt.datetime | None = None) -> RunDir:
    """Create a new, empty run directory with a unique id under ``root``.

    Raises
    ------
    RecordingError
        ``root`` cannot be created or written.
    """
    base = Path(root)
    t = (now or dt.datetime.now(dt.UTC)).strftime("%Y%m%d-%H%M%S")
    try:
        base.mkdir(parents=True, exist_ok=True)
        for _ in range(100):
            path = base / f"{t}-{secrets.token_hex(3)}"
            try:
                path.mkdir()
            except FileExistsError:
                continue
            _fsync_dir(base)
            return RunDir(path)
    except OSError as exc:
        raise RecordingError(f"cannot create a run under {base}: {exc.strerror}") from exc
    raise RecordingError(f"no unique run id under {base} after 100 tries")


def open_run(path: str | Path) -> RunDir:
    """An existing run directory (RecordingError if it holds no run)."""
    p = Path(path)
    rd = RunDir(p)
    if not p.is_dir() or not (rd.mcap.exists() or rd.mcap_partial.exists()):
        raise RecordingError(f"{p} is not a run directory (no {MCAP_NAME} or {MCAP_NAME}{PARTIAL})")
    return rd


def finish_file(partial: Path) -> Path:
    """Rename ``X.partial`` to ``X`` (never replacing an existing ``X``) and fsync the dir."""
    if partial.suffix != PARTIAL:
        raise RecordingError(f"{partial} is not a {PARTIAL} file")
    final = partial.with_suffix("")
    try:
        os.link(partial, final)
        os.unlink(partial)
    except FileExistsError:
        raise RecordingError(f"{final} exists: a finished file is never replaced") from None
    except OSError as exc:
        raise RecordingError(f"cannot finish {partial}: {exc.strerror}") from exc
    _fsync_dir(final.parent)
    return final


@dataclass
class RunInfo:
    """A summary of one run (``rigdaq info``, ``rigdaq ls``)."""

    id: str
    path: Path
    state: str
    rig: str = ""
    start_ns: int | None = None
    duration_s: float | None = None
    steps: list[dict[str, Any]] = field(default_factory=list)
    aborts: list[str] = field(default_factory=list)
    link_health: dict[str, Any] = field(default_factory=dict)
    recorder: dict[str, Any] = field(default_factory=dict)
    files: dict[str, int] = field(default_factory=dict)
    exit_status: str | None = None
    stop_reason: str = ""

    @property
    def started(self) -> str:
        """Start time, ISO 8601 UTC (or '?')."""
        if self.start_ns is None:
            return "?"
        return dt.datetime.fromtimestamp(self.start_ns / 1e9, dt.UTC).isoformat(timespec="seconds")


def _state(rd: RunDir) -> str:
    if rd.mcap.exists() and (rd.path / REPORT_NAME).exists():
        return "recovered"
    if rd.mcap.exists():
        return "finished"
    return "unfinished"


def _steps(events: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[str]]:
    steps: dict[int, dict[str, Any]] = {}
    aborts = []
    for e in events:
        d = e.get("data", {})
        if e["kind"] == "step_start":
            steps[d.get("index", len(steps))] = {
                **d,
                "start_ns": e["t_ns"],
                "status": "open",
                "sample_start": d.get("sample", -1),
            }
        elif e["kind"] == "step_end" and d.get("index") in steps:
            steps[d["index"]].update(
                end_ns=e["t_ns"], status=d.get("status", "done"), sample_end=d.get("sample", -1)
            )
        elif e["kind"] == "abort":
            aborts.append(str(d.get("reason", e.get("message", ""))))
    return [steps[k] for k in sorted(steps)], aborts


def run_info(path: str | Path) -> RunInfo:
    """Summarise a run from its MCAP metadata and events (chunks are not read)."""
    from rigdaq.record.mcap_reader import McapRunReader

    rd = open_run(path)
    info = RunInfo(rd.id, rd.path, _state(rd))
    info.files = {p.name: p.stat().st_size for p in sorted(rd.path.iterdir()) if p.is_file()}
    events: list[dict[str, Any]] = []
    for m in McapRunReader(rd.source_mcap).metadata():
        if m.name == "rigdaq.event":
            events.append(json.loads(m.metadata["json"]))
        elif m.name == "rig":
            info.rig = m.metadata.get("name", "")
        elif m.name == "run":
            info.start_ns = int(m.metadata.get("start_ns", 0)) or None
        elif m.name == "link_health":
            info.link_health = json.loads(m.metadata.get("json", "{}"))
        elif m.name == "rigdaq.recorder":
            info.recorder = json.loads(m.metadata.get("stats", "{}"))
    info.steps, info.aborts = _steps(events)
    for e in events:
        if e["kind"] == "stop":
            info.exit_status = str(e["data"].get("exit_status"))
            info.stop_reason = str(e["data"].get("reason", ""))
    times = [e["t_ns"] for e in events]
    if info.start_ns is None and times:
        info.start_ns = min(times)
    if info.start_ns is not None and times:
        info.duration_s = (max(times) - info.start_ns) / 1e9
    return info


def list_runs(root: str | Path = "recordings") -> list[RunInfo]:
    """Every run under ``root``, oldest first (directories without a run are skipped)."""
    base = Path(root)
    if not base.is_dir():
        return []
    out = []
    for p in sorted(base.iterdir()):
        if p.is_dir() and ((p / MCAP_NAME).exists() or (p / (MCAP_NAME + PARTIAL)).exists()):
            out.append(run_info(p))
    return out
