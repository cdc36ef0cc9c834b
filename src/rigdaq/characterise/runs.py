"""Run a characterisation programme, resumably: each run recorded once, found again by its key.

The programme's runs (:mod:`rigdaq.characterise.programme`) are recorded under ``OUT/runs/``
and listed in ``OUT/runs.yaml`` (``<position>/<name>: <run id>``), written after every finished
run. A run already listed there, with its run file, is never repeated; a run at a hanger
position other than the rig file's waits: the operator moves the hangers, sets
``hangers.position`` in the rig file and runs the command again. Recorded runs from elsewhere
are taken by listing them in ``runs.yaml`` by hand (``docs/characterise.md``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from rigdaq.analysis.loaded_length import TABLE_2_1
from rigdaq.characterise.programme import Programme, ProgrammeRun
from rigdaq.config.rig import Rig
from rigdaq.errors import ConfigError, RigdaqError
from rigdaq.report.outputs import Progress

__all__ = ["MANIFEST", "Recorded", "read_manifest", "record_programme"]

MANIFEST = "runs.yaml"
Prompt = Callable[[str], None]


@dataclass(frozen=True)
class Recorded:
    """What the programme has on disk: run directory by key, and the runs still to record."""

    runs: dict[str, Path]
    waiting: tuple[ProgrammeRun, ...]
    recorded_now: tuple[str, ...]


def read_manifest(out: Path) -> dict[str, Path]:
    """``runs.yaml`` of a programme directory: key -> run directory (empty if none yet).

    Raises
    ------
    ConfigError
        The file is not a mapping of keys to run directories.
    """
    path = out / MANIFEST
    if not path.is_file():
        return {}
    data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise ConfigError(path, "", data, "a mapping '<position>/<run name>: <run directory>'")
    return {
        str(k): (out / "runs" / v) if not Path(v).is_absolute() else Path(v)
        for k, v in data.items()
    }


def _write_manifest(out: Path, runs: dict[str, Path]) -> None:
    """Replace ``runs.yaml`` atomically (it only ever gains entries)."""
    base = out / "runs"
    data = {
        k: (os.path.relpath(p, base) if p.is_relative_to(base) else str(p)) for k, p in runs.items()
    }
    tmp = out / f"{MANIFEST}.partial"
    tmp.write_text(
        "# runs of this characterisation programme: <position>/<run name>: run directory\n"
        + yaml.safe_dump(data, sort_keys=False),
        encoding="utf-8",
    )
    tmp.replace(out / MANIFEST)


def _done(path: Path) -> bool:
    return (path / "run.h5").is_file()


def hanger_text(position: str) -> str:
    """``Pos3 (front 490 mm, rear 458 mm)``: a Table 2.1 position for the operator."""
    front, rear = TABLE_2_1[position]
    return f"{position} (front {front * 1e3:.0f} mm, rear {rear * 1e3:.0f} mm)"


def record_programme(
    programme: Programme,
    rig: Rig,
    out: Path,
    run_one: Callable[[ProgrammeRun], Path],
    *,
    prompt: Prompt,
    say: Progress,
    record: bool = True,
) -> Recorded:
    """Record every run of the programme not recorded yet at the rig file's hanger position.

    Parameters
    ----------
    run_one : callable
        Records one run (a sequence on the rig) and returns its run directory; it raises a
        RigdaqError when the run does not end in success (the programme stops there, the
        run's data are kept by the recorder and it is tried again next time).
    prompt : callable
        Told, before the first run at a position, which hanger position to check (the
        operator's confirmation on a real rig).
    record : bool
        False: record nothing, only report what is there and what is missing.
    """
    out.mkdir(parents=True, exist_ok=True)
    runs = {k: p for k, p in read_manifest(out).items() if _done(p)}
    here = rig.hangers.position
    waiting: list[ProgrammeRun] = []
    now: list[str] = []
    prompted = False
    for run in programme.runs:
        key = run.key(here)
        if key in runs:
            say(f"{key}: recorded already ({runs[key].name}), not repeated")
            continue
        if (run.position or here) != here or not record:
            waiting.append(run)
            continue
        if not prompted:
            prompt(f"hangers at {hanger_text(here)} as the rig file says")
            prompted = True
        say(f"{key}: recording {run.sequence.name} ({run.sequence.description})")
        runs[key] = run_one(run)
        now.append(key)
        _write_manifest(out, runs)
    return Recorded(runs, tuple(waiting), tuple(now))


def require(recorded: Recorded, programme: Programme, position: str) -> None:
    """Refuse to analyse a position whose training runs are missing."""
    missing = [t for t in programme.training if f"{position}/{t}" not in recorded.runs]
    if missing:
        raise RigdaqError(
            f"{programme.path}: position {position} has no recorded training run "
            f"{', '.join(missing)}; record it first"
        )
