"""Read a recorded run for analysis: signals, steps, link health, hanger spans and sim truth.

A run is a run directory (``recordings/<id>/``) or its HDF5 run file (layout in
:mod:`rigdaq.record.hdf5`). :func:`load_run` reads what the fit, comparison and report need;
:func:`signal_window` picks the samples of the signal steps.

Step windows: from the ``/steps`` table's sample numbers (``sample_start``, ``sample_end``),
which place each step on ``/time`` exactly, whether the rig ran in real time or stepped.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml
from numpy.typing import NDArray

from rigdaq.config.truth import AnySpringTruth, load_truth
from rigdaq.errors import RecordingError, SignalError
from rigdaq.record.hdf5_read import read_dataset, read_meta, reading

__all__ = ["RunData", "StepWindow", "load_run", "resolve_run_file", "signal_window"]

FloatArray = NDArray[np.float64]
HDF5_NAME = "run.h5"


@dataclass(frozen=True)
class StepWindow:
    """One step of the run and its samples ``[start, stop)`` in the run file's rows."""

    index: int
    name: str
    type: str
    status: str
    start: int
    stop: int


@dataclass(frozen=True)
class RunData:
    """What a run file holds for analysis (SI units, compression negative).

    ``force`` is the actuator load cell (the measured spring force, ``/actuator_force``),
    ``loadcell_spring_force`` the 6clc sum -(FzF + FzR); ``hangers`` columns are FxF, FzF,
    FxR, FzR; ``lf``, ``lr`` the rig's hanger spans [m]; ``truth`` the virtual spring's
    parameters when the rig names a simulation file that can be read, with the true hanger
    contact points relative to each 6clc centre (``contact_points``, for the predicted moments).
    """

    path: Path
    run_dir: Path
    run_id: str
    rig_name: str
    sample_rate: float
    t: FloatArray
    x: FloatArray
    force: FloatArray
    loadcell_spring_force: FloatArray
    front: FloatArray
    rear: FloatArray
    hangers: FloatArray
    steps: tuple[StepWindow, ...]
    link_health: dict[str, Any]
    lf: float
    lr: float
    hanger_position: str
    truth: AnySpringTruth | None = None
    truth_source: str = ""
    contact_points: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    @property
    def analysis_dir(self) -> Path:
        """Where fits and reports of this run go: ``<run dir>/analysis``."""
        return self.run_dir / "analysis"

    @property
    def signal_steps(self) -> tuple[StepWindow, ...]:
        """The steps of type ``signal``."""
        return tuple(s for s in self.steps if s.type == "signal")


def resolve_run_file(run: str | Path) -> Path:
    """The HDF5 run file of a run directory (or the file itself).

    Raises
    ------
    RecordingError
        No such file; a directory without ``run.h5`` suggests ``rigdaq process RUN``.
    """
    p = Path(run)
    if p.is_file():
        return p
    if p.is_dir():
        h5 = p / HDF5_NAME
        if h5.is_file():
            return h5
        raise RecordingError(
            f"{p}: no {HDF5_NAME} in the run directory; derive it with `rigdaq process {p}`"
        )
    raise RecordingError(f"{p}: no such run directory or run file")


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _table_windows(f: h5py.File, t: FloatArray) -> list[StepWindow]:
    """Windows from the step table: its sample numbers where known, else its times."""
    if "steps" not in f:
        return []
    rows = read_dataset(f, "steps")
    names = rows.dtype.names or ()
    sample = read_dataset(f, "sample") if "sample_start" in names and "sample" in f else None
    out = []
    for r in rows:
        end = float(r["end"]) if np.isfinite(r["end"]) else float(t[-1]) + 1.0
        lo, hi = np.searchsorted(t, [float(r["start"]), end])
        if sample is not None and int(r["sample_end"]) >= 0:
            hi = np.searchsorted(sample, int(r["sample_end"]), side="right")
            if int(r["sample_start"]) >= 0:
                lo = np.searchsorted(sample, int(r["sample_start"]))
        out.append(
            StepWindow(
                int(r["index"]),
                _text(r["name"]),
                _text(r["type"]),
                _text(r["status"]),
                int(lo),
                int(hi),
            )
        )
    return out


def _spans(meta: dict[str, dict[str, str]]) -> tuple[float, float, str]:
    from rigdaq.analysis.loaded_length import TABLE_2_1

    rig = yaml.safe_load(meta.get("rig", {}).get("yaml", "") or "{}") or {}
    hangers = rig.get("hangers", {}) or {}
    position = str(hangers.get("position", "Normal"))
    if position in TABLE_2_1:
        lf, lr = TABLE_2_1[position]
        return lf, lr, position
    front, rear = (_metres(hangers.get(k)) for k in ("front", "rear"))
    if front is None or rear is None:
        lf, lr = TABLE_2_1["Normal"]
        return lf, lr, "Normal (assumed)"
    return front, rear, position


def _metres(value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, int | float):
        return float(value)
    number, _, unit = str(value).partition(" ")
    scale = {"": 1.0, "m": 1.0, "mm": 1e-3, "cm": 1e-2}.get(unit.strip())
    return None if scale is None else float(number) * scale


def _truth_file(meta: dict[str, dict[str, str]]) -> Path | None:
    """The simulation file the run's rig names, if it still exists inside the rig file's
    directory (a path from a recording is data: it never leads elsewhere)."""
    rec = meta.get("rig", {})
    try:
        rig = yaml.safe_load(rec.get("yaml", "") or "{}") or {}
    except yaml.YAMLError:
        return None
    sim = rig.get("simulation") if isinstance(rig, dict) else None
    if not isinstance(sim, str) or not sim:
        return None
    base = Path(rec.get("path", ".")).parent.resolve()
    path = (base / sim).resolve()
    return path if path.is_relative_to(base) and path.is_file() else None


def _rate(t: FloatArray) -> float:
    """The sample rate [Hz] of a time column of at least 2 samples (median interval)."""
    return float(1.0 / np.median(np.diff(t)))


def _time(f: h5py.File, path: Path) -> FloatArray:
    """``/time``, refused below 2 samples: nothing to fit or report, no interval for a rate."""
    t = read_dataset(f, "time")
    if t.size < 2:
        raise SignalError(
            f"no samples to fit in {path.parent}: {path.name} holds {t.size} sample"
            f"{'' if t.size == 1 else 's'} (nothing to fit or report)"
        )
    return t


def _link_health(f: h5py.File) -> dict[str, Any]:
    """The run's link-health summary (empty when the file has none)."""
    if "link_health/json" not in f:
        return {}
    return json.loads(_text(read_dataset(f, "link_health/json").item()))


def load_run(run: str | Path, truth: str | Path | None = None) -> RunData:
    """Read a run for analysis.

    Parameters
    ----------
    run : path
        Run directory or HDF5 run file.
    truth : path, optional
        Simulation truth file (``rigs/sim/*.sim.yaml``) to compare a fit with; default the
        one the run's rig file names, if it still exists.

    Raises
    ------
    RecordingError
        The file is missing or not a rigdaq run file.
    SignalError
        The run holds fewer than 2 samples ("no samples to fit in RUN"), before any numerics.
    """
    path = resolve_run_file(run)
    with reading(path) as f:
        if "displacement" not in f or "actuator_force" not in f:
            raise RecordingError(f"{path}: not a rigdaq run file (no /displacement)")
        meta = read_meta(f)
        t = _time(f, path)
        rate = float(f.attrs["sample_rate"]) if "sample_rate" in f.attrs else _rate(t)
        steps = _table_windows(f, t)
        health = _link_health(f)
        data = {
            k: read_dataset(f, k)
            for k in ("displacement", "actuator_force", "loadcell_spring_force", "loads/front",
                      "loads/rear", "hangers")
        }  # fmt: skip
    lf, lr, position = _spans(meta)
    truth_path = Path(truth) if truth else _truth_file(meta)
    sim = load_truth(truth_path) if truth_path else None
    run_dir = path.parent
    return RunData(
        path=path,
        run_dir=run_dir,
        run_id=meta.get("run", {}).get("id", "") or run_dir.name,
        rig_name=meta.get("rig", {}).get("name", "?"),
        sample_rate=rate,
        t=t,
        x=data["displacement"],
        force=data["actuator_force"],
        loadcell_spring_force=data["loadcell_spring_force"],
        front=data["loads/front"],
        rear=data["loads/rear"],
        hangers=data["hangers"],
        steps=tuple(steps),
        link_health=health,
        lf=lf,
        lr=lr,
        hanger_position=position,
        truth=sim.spring if sim else None,
        truth_source=str(truth_path or ""),
        contact_points={} if sim is None else {"front": sim.front.point, "rear": sim.rear.point},
    )


def signal_window(run: RunData, step: int | None = None) -> NDArray[np.intp]:
    """Rows to analyse: from the first signal step's start to the last one's end, finite only.

    The range is contiguous (the model's state carries through rests between signals);
    ``step`` picks that one step (any type). Rows with NaN displacement or force (lost
    samples) are dropped.

    Raises
    ------
    SignalError
        The run has no signal step, ``step`` is not one of its steps, or no finite sample
        is left.
    """
    if step is None:
        chosen = run.signal_steps
        if not chosen:
            raise SignalError(f"{run.path}: the run has no signal steps to analyse")
    else:
        chosen = tuple(s for s in run.steps if s.index == step)
        if not chosen:
            valid = ", ".join(str(s.index) for s in run.steps)
            raise SignalError(f"{run.path}: no step {step} (steps: {valid})")
    lo, hi = chosen[0].start, chosen[-1].stop
    rows = np.arange(lo, hi)
    keep = np.isfinite(run.x[rows]) & np.isfinite(run.force[rows])
    rows = rows[keep]
    if rows.size < 100:
        raise SignalError(f"{run.path}: only {rows.size} finite samples in the chosen steps")
    return rows
