"""Run directories under ``recordings/``: unique ids, ``*.partial`` files, listing, summaries.

A run is one directory ``<root>/<run id>/`` created with ``mkdir`` (atomic: it fails if the
name exists, so two runs never share one, even started in the same second by two processes).
Its files are written as ``run.mcap.partial`` / ``run.h5.partial`` and renamed to
``run.mcap`` / ``run.h5`` once finished; a rename never replaces an existing file.

Run id: ``YYYYMMDD-HHMMSS-xxxxxx`` (UTC start time, six random hex digits).
"""

from __future__ import annotations

import datetime as dt
import math
import os
import secrets
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rigdaq.errors import RecordingError
from rigdaq.record.losses import Losses
from rigdaq.record.mcap_reader import McapRunReader, event_of, json_field
from rigdaq.record.mcap_records import Damage
from rigdaq.record.message_runs import MessageRun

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


def fsync_dir(path: Path) -> None:
    """fsync a directory: a rename or a new file in it survives a power loss."""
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
            fsync_dir(base)
            return RunDir(path)
    except OSError as exc:
        raise RecordingError(f"cannot create a run under {base}: {exc.strerror}") from exc
    raise RecordingError(f"no unique run id under {base} after 100 tries")


def open_run(path: str | Path) -> RunDir:
    """An existing run directory (RecordingError if it holds no run, or if its MCAP is not a
    regular file: a FIFO or a device in a copied run must not block or read without end)."""
    p = Path(path)
    rd = RunDir(p)
    if not p.is_dir() or not (rd.mcap.exists() or rd.mcap_partial.exists()):
        raise RecordingError(f"{p} is not a run directory (no {MCAP_NAME} or {MCAP_NAME}{PARTIAL})")
    if not stat.S_ISREG(os.stat(rd.source_mcap).st_mode):
        raise RecordingError(f"{rd.source_mcap} is not a regular file: refused to read it")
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
    fsync_dir(final.parent)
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
    losses: Losses | None = None
    """What a verifying read lost (``run_info(verify=True)``), else None."""
    damage: list[Damage] = field(default_factory=list)
    """Damaged records met reading the metadata (chunks are checked only when verifying)."""

    def count(self, record: str, key: str) -> int:
        """The sum of the per-bus counts ``recorder[key]`` or the count ``link_health[key]``
        (0 where absent or not numbers: the values come from a recording)."""
        value = (self.recorder if record == "recorder" else self.link_health).get(key, 0)
        values = value.values() if isinstance(value, dict) else [value]
        return sum(int(v) for v in values if isinstance(v, int | float) and math.isfinite(v))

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
        d = e["data"]
        if not isinstance(d.get("index", 0), int):  # a damaged or foreign event
            continue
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


def _verify(reader: McapRunReader) -> Losses:
    """Read every chunk (CRC checked; frames not decoded) and gather what is lost."""
    losses = Losses()
    for rec in reader.records():
        if isinstance(rec, MessageRun) and rec.channel.topic.startswith("/can/"):
            losses.add(rec.channel.topic, *rec.frame_numbers())
    losses.damage = list(reader.damage)
    return losses


def run_info(path: str | Path, *, verify: bool = False) -> RunInfo:
    """Summarise a run from its MCAP metadata and events; with ``verify`` every chunk is read
    and checked too (``losses``: damaged chunks, frame sequence gaps)."""
    rd = open_run(path)
    info = RunInfo(rd.id, rd.path, _state(rd))
    info.files = {p.name: p.stat().st_size for p in sorted(rd.path.iterdir()) if p.is_file()}
    events: list[dict[str, Any]] = []
    reader = McapRunReader(rd.source_mcap)
    for m in reader.metadata():
        if m.name == "rigdaq.event":
            e = event_of(m)
            if e is not None:
                events.append(e)
        elif m.name == "rig":
            info.rig = m.metadata.get("name", "")[:64]
        elif m.name == "run":
            start = m.metadata.get("start_ns", "0")
            info.start_ns = int(start) if start.isdigit() and 0 < len(start) < 20 else None
        elif m.name == "link_health":
            info.link_health = json_field(m, "json")
        elif m.name == "rigdaq.recorder":
            info.recorder = json_field(m, "stats")
    info.damage = list(reader.damage)
    if verify:
        info.losses = _verify(McapRunReader(rd.source_mcap))
    info.steps, info.aborts = _steps(events)
    for e in events:
        data = e.get("data")
        if e.get("kind") == "stop" and isinstance(data, dict):
            info.exit_status = str(data.get("exit_status"))[:32]
            info.stop_reason = str(data.get("reason", ""))[:200]
    times = [int(e["t_ns"]) for e in events]
    if info.start_ns is None and times:
        info.start_ns = min(times)
    if info.start_ns is not None and times:
        info.duration_s = (max(times) - info.start_ns) / 1e9
    return info


def list_runs(root: str | Path = "recordings") -> list[RunInfo]:
    """Every run under ``root``, oldest first (directories without a run are skipped; a run
    whose MCAP cannot be read at all is listed as ``unreadable``, its error in ``damage``)."""
    base = Path(root)
    if not base.is_dir():
        return []
    out = []
    for p in sorted(base.iterdir()):
        if p.is_dir() and ((p / MCAP_NAME).exists() or (p / (MCAP_NAME + PARTIAL)).exists()):
            try:
                out.append(run_info(p))
            except RecordingError as exc:
                out.append(RunInfo(p.name, p, "unreadable", damage=[Damage(0, 0, str(exc))]))
    return out
