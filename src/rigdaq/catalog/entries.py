"""A run directory's catalog entry (its rows), read from its recording, derived files and fits.

:func:`run_entry` is the one reader: ``rigdaq run``, ``process`` and ``fit`` index it
(:meth:`rigdaq.catalog.db.Catalog.index_run`) after they write, and ``catalog rebuild`` reads
every run with it. The MCAP's metadata and events are read (not its chunks); each HDF5
file's ``/meta`` and each ``analysis/fit-*.yaml``.
"""

from __future__ import annotations

import datetime as dt
import functools
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rigdaq.config.calibration import load_calibration
from rigdaq.errors import ConfigError, shown
from rigdaq.record.hdf5_read import read_meta, reading
from rigdaq.record.mcap_reader import read_metadata
from rigdaq.record.metadata import plain_name, sha256_text
from rigdaq.record.run import HDF5_NAME, MCAP_NAME, RunDir, RunInfo, run_info

__all__ = ["Derivation", "FileEntry", "FitEntry", "RunEntry", "run_entry", "run_status"]

_KINDS = ("rig", "dbc", "calibration", "matrix", "sequence", "signals")


@dataclass(frozen=True)
class FileEntry:
    """One embedded file: kind (rig, dbc, calibration, ...), name (cell, bus), path, hash and,
    for a calibration, its values."""

    kind: str
    name: str
    path: str
    sha256: str
    youngs_modulus: float | None = None
    area: float | None = None
    date: str | None = None
    method: str | None = None


@dataclass(frozen=True)
class Derivation:
    """The recording (``run.mcap``) or a file derived from it, with the files it embeds."""

    path: str
    calibration_sha256: str
    calibration_dir: str
    processed_utc: str
    files: tuple[FileEntry, ...]

    @property
    def calibrations(self) -> dict[str, FileEntry]:
        """Cell -> the entry of its calibration file."""
        return {f.name: f for f in self.files if f.kind == "calibration"}


@dataclass(frozen=True)
class FitEntry:
    """One ``analysis/fit-*.yaml``: model, fitted file, parameter values and metrics."""

    path: str
    model: str
    run_file: str
    samples: int | None
    rms_error: float | None
    parameters: dict[str, float]
    metrics: dict[str, float]


@dataclass(frozen=True)
class RunEntry:
    """Everything the catalog keeps of one run."""

    info: RunInfo
    status: str
    spring: str
    setup: str
    sequence: str
    rig_sha256: str
    derivations: tuple[Derivation, ...]
    fits: tuple[FitEntry, ...] = field(default=())
    location: str = ""  # the run directory's URL, when these rows were read from a copy

    @property
    def current(self) -> Derivation:
        """The newest processing (the recording itself while nothing was derived)."""
        return self.derivations[-1]


def run_status(info: RunInfo) -> str:
    """success, abort, fail (a failed step: the bus was lost), unfinished or recovered."""
    ends = {s.get("status") for s in info.steps}
    if "failed" in ends:
        return "fail"
    if info.aborts or "aborted" in ends:
        return "abort"
    if info.state != "finished":
        return info.state
    return "success"


@functools.lru_cache(maxsize=4096)
def _calibration_values(cell: str, text: str) -> tuple[tuple[str, Any], ...]:
    """E, A, date and method of an embedded calibration, validated as the file would be
    (cached: a lab has few distinct calibrations and many runs using each). ``cell`` has
    passed :func:`~rigdaq.record.metadata.plain_name`."""
    with tempfile.TemporaryDirectory(prefix="rigdaq-catalog-") as tmp:
        path = Path(tmp) / f"{cell}.yaml"
        path.write_text(text, encoding="utf-8")
        try:
            cal = load_calibration(path)
        except ConfigError:
            return ()
    return (
        ("youngs_modulus", cal.youngs_modulus),
        ("area", cal.area),
        ("date", cal.date),
        ("method", cal.method),
    )


def _files(meta: dict[str, dict[str, str]], source: Path) -> tuple[FileEntry, ...]:
    """The entries of the files embedded in ``meta`` (read from ``source``); a calibration's
    cell name must be a plain name (:func:`~rigdaq.record.metadata.plain_name`)."""
    out = []
    for key, rec in sorted(meta.items()):
        kind, _, name = key.partition("/")
        if kind not in _KINDS or "sha256" not in rec:
            continue
        cal = kind == "calibration"
        if cal:
            plain_name(name, source=source, key=f"record {shown(key)}")
        values = dict(_calibration_values(name, rec.get("yaml", ""))) if cal else {}
        out.append(FileEntry(kind, name, rec.get("path", ""), rec["sha256"], **values))
    return tuple(out)


def _cal_hash(files: tuple[FileEntry, ...]) -> str:
    return sha256_text("".join(f.sha256 for f in files if f.kind == "calibration"))


def _calibration_dir(files: tuple[FileEntry, ...]) -> str:
    dirs = {str(Path(f.path).parent) for f in files if f.kind == "calibration" and f.path}
    return dirs.pop() if len(dirs) == 1 else ""


def _h5_meta(path: Path) -> dict[str, dict[str, str]]:
    with reading(path, "meta") as f:
        return read_meta(f)


def _derived(run_dir: Path, started: str) -> list[Derivation]:
    out: list[tuple[str, int, Derivation]] = []
    files = [run_dir / HDF5_NAME, *sorted((run_dir / "processed").glob("*.h5"))]
    for p in files:
        if not p.is_file():
            continue
        meta = _h5_meta(p)
        fr = _files(meta, p)
        proc = meta.get("processing", {})
        d = Derivation(
            str(p.relative_to(run_dir)),
            proc.get("calibration_sha256") or _cal_hash(fr),
            proc.get("calibration_dir", "recorded"),
            proc.get("processed_utc", started),
            tuple(f for f in fr if f.kind == "calibration"),
        )
        out.append((d.processed_utc, p.stat().st_mtime_ns, d))
    # newest last; the file time orders two processings of the same second
    return [d for *_, d in sorted(out, key=lambda t: t[:2])]


def _number(v: Any) -> float | None:
    return float(v) if isinstance(v, int | float) else None


def _fits(run_dir: Path) -> tuple[FitEntry, ...]:
    out = []
    for p in sorted((run_dir / "analysis").glob("fit-*.yaml")):
        data = yaml.safe_load(p.read_text()) or {}
        if not isinstance(data, dict) or data.get("rigdaq") != "fit/1":
            continue
        params = {k: float(v["value"]) for k, v in (data.get("parameters") or {}).items()}
        metrics = {
            k: float(v) for k, v in (data.get("metrics") or {}).items() if _number(v) is not None
        }
        samples = data.get("samples")
        out.append(
            FitEntry(
                str(p.relative_to(run_dir)),
                str(data.get("model", "")),
                str(data.get("run_file", "")),
                int(samples) if isinstance(samples, int) else None,
                _number(data.get("rms_error")),
                params,
                metrics,
            )
        )
    return tuple(out)


def run_entry(path: str | Path) -> RunEntry:
    """Read a run directory's catalog rows.

    Raises
    ------
    RecordingError
        The directory holds no run, or its MCAP or an HDF5 file is unreadable.
    """
    info = run_info(path)
    rd = info.path
    meta = read_metadata(RunDir(rd).source_mcap)
    rig: Any = yaml.safe_load(meta.get("rig", {}).get("yaml", "") or "{}") or {}
    seq: Any = yaml.safe_load(meta.get("sequence", {}).get("yaml", "") or "{}") or {}
    files = _files(meta, RunDir(rd).source_mcap)
    recorded = Derivation(MCAP_NAME, _cal_hash(files), _calibration_dir(files), info.started, files)
    derived = _derived(rd, info.started)
    return RunEntry(
        info=info,
        status=run_status(info),
        spring=str(rig.get("spring", "")) if isinstance(rig, dict) else "",
        setup=str(rig.get("setup", "")) if isinstance(rig, dict) else "",
        sequence=str(seq.get("name", "")) if isinstance(seq, dict) else "",
        rig_sha256=meta.get("rig", {}).get("sha256", ""),
        derivations=(recorded, *derived),
        fits=_fits(rd),
    )


def now_utc() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
