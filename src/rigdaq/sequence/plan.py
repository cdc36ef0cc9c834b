"""A sequence as a plan: numbered steps, each a setpoint history at the stream rate.

Following bluesky's idea, the plan is plain immutable data made before anything moves:
``build_plan`` is a dry run (list it, plot it, check it), and only the runner moves the actuator.
Steps are numbered continuously, so a resumed run keeps its numbering.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rigdaq.config.rig import Limits, Rig
from rigdaq.config.sequence import SequenceConfig, StepConfig
from rigdaq.config.validate import validate_sequence
from rigdaq.errors import RigdaqError, SignalError
from rigdaq.record.mcap_reader import read_events
from rigdaq.record.run import open_run
from rigdaq.signals import (
    LimitViolation,
    SignalLibrary,
    check_limits,
    finite_differences,
    make_signal,
    smooth_steps,
)

ZERO_CHECK = 1.0
"""Seconds at rest measured before and after every signal step for the zero drift."""


@dataclass(frozen=True)
class PlannedStep:
    """One step: absolute setpoints [m] at ``rate`` [Hz], starting where the last one ended."""

    index: int
    kind: str  # tare, zero-check, signal, dwell, ramp, hold
    label: str
    setpoints: NDArray[np.float64]
    rate: float

    @property
    def duration(self) -> float:
        return self.setpoints.size / self.rate

    @property
    def start(self) -> float:
        return float(self.setpoints[0])

    @property
    def end(self) -> float:
        return float(self.setpoints[-1])


def _n(duration: float, rate: float) -> int:
    return max(1, round(duration * rate))


def _ramp(x0: float, x1: float, duration: float, rate: float) -> NDArray[np.float64]:
    n = _n(duration, rate)
    t = np.arange(1, n + 1) / rate
    return smooth_steps(t, [0.0, n / rate], [x0, x1])


def _signal(step: StepConfig, rate: float, library: SignalLibrary | None) -> NDArray[np.float64]:
    _, x = make_signal(step.signal, rate, library, step.seed)
    return np.tile(step.offset + step.scale * x, step.repeat)


def _steps(
    seq: SequenceConfig, rate: float, library: SignalLibrary | None, x0: float
) -> Iterator[tuple[str, str, NDArray[np.float64]]]:
    pos = x0
    for s in seq.steps:
        if s.kind == "tare":
            yield "tare", "tare", np.full(_n(s.duration, rate), pos)
        elif s.kind == "dwell":
            yield "dwell", f"dwell {s.duration:g} s", np.full(_n(s.duration, rate), pos)
        elif s.kind == "ramp":
            yield (
                "ramp",
                f"ramp to {s.position * 1e3:g} mm",
                _ramp(pos, s.position, s.duration, rate),
            )
            pos = s.position
        elif s.kind == "hold":
            x = np.concatenate(
                [_ramp(pos, s.position, s.ramp, rate), np.full(_n(s.duration, rate), s.position)]
            )
            yield "hold", f"hold {s.position * 1e3:g} mm for {s.duration:g} s", x
            pos = s.position
        else:
            x = _signal(s, rate, library)
            if abs(x[0] - pos) > 1e-9:
                raise SignalError(
                    f"{seq.path}: signal {s.signal!r} starts at {x[0] * 1e3:g} mm, the rig is at "
                    f"{pos * 1e3:g} mm: add a ramp step before it"
                )
            yield "zero-check", f"zero check before {s.signal}", np.full(_n(ZERO_CHECK, rate), pos)
            label = f"signal {s.signal}" + (f" x{s.repeat}" if s.repeat > 1 else "")
            yield "signal", label, x
            pos = float(x[-1])
            yield "zero-check", f"zero check after {s.signal}", np.full(_n(ZERO_CHECK, rate), pos)


def build_plan(
    seq: SequenceConfig,
    rate: float,
    library: SignalLibrary | None = None,
    start_position: float = 0.0,
) -> tuple[PlannedStep, ...]:
    """Expand a sequence into numbered steps of setpoints at ``rate`` [Hz]."""
    return tuple(
        PlannedStep(i, kind, label, x, rate)
        for i, (kind, label, x) in enumerate(_steps(seq, rate, library, start_position))
    )


def check_plan(plan: tuple[PlannedStep, ...], limits: Limits) -> None:
    """Refuse a plan that leaves the stroke or exceeds velocity or acceleration, before motion.

    The whole setpoint history is checked at once, so step joins are checked too; the error
    names the step, the time within the run and the offending value.
    """
    if not plan:
        return
    x = np.concatenate([s.setpoints for s in plan])
    t = np.arange(x.size) / plan[0].rate
    try:
        check_limits(
            t,
            x,
            stroke=limits.stroke,
            max_velocity=limits.velocity,
            max_acceleration=limits.acceleration,
            name="sequence",
        )
    except LimitViolation as exc:
        ends = np.cumsum([s.setpoints.size for s in plan]) / plan[0].rate
        step = plan[min(int(np.searchsorted(ends, exc.time, side="right")), len(plan) - 1)]
        raise SignalError(f"{exc} (step {step.index}: {step.label})") from None


def checked_plan(
    seq: SequenceConfig, rig: Rig, library: SignalLibrary | None = None
) -> tuple[PlannedStep, ...]:
    """The plan of ``seq`` on ``rig``, refused as ``rigdaq run`` refuses it (what ``rigdaq
    check --sequence`` and ``run`` check before anything moves): the sequence against the rig
    (:func:`rigdaq.config.validate.validate_sequence`: its size, its tares), then the plan
    built at the setpoint rate and checked against the rig's limits, as the runner builds it."""
    validate_sequence(seq, rig)
    plan = build_plan(seq, rig.can.setpoint.rate, library)
    check_plan(plan, rig.limits)
    return plan


@dataclass(frozen=True)
class PlanExtremes:
    """What a plan asks of the actuator: lowest and highest position [m], largest speed [m/s]
    and acceleration [m/s^2] (finite differences over the whole plan, step joins included),
    and its duration [s]."""

    minimum: float
    maximum: float
    peak_velocity: float
    peak_acceleration: float
    duration: float


def plan_extremes(plan: tuple[PlannedStep, ...]) -> PlanExtremes:
    """The extremes :func:`check_plan` compares with the limits, for a dry run's table."""
    if not plan:
        return PlanExtremes(0.0, 0.0, 0.0, 0.0, 0.0)
    x = np.concatenate([s.setpoints for s in plan])
    t = np.arange(x.size) / plan[0].rate
    v, a = finite_differences(t, x)
    return PlanExtremes(
        float(x.min()),
        float(x.max()),
        float(np.abs(v).max()),
        float(np.abs(a).max()),
        x.size / plan[0].rate,
    )


def signal_cycles(step: PlannedStep) -> float:
    """Load cycles of a step's setpoints: half the number of direction reversals."""
    d = np.diff(step.setpoints)
    s = np.sign(d[np.abs(d) > 1e-9])
    return float(np.count_nonzero(np.diff(s) != 0)) / 2.0


def resume_point(run: str | Path) -> tuple[int, float, str]:
    """(first step not done, cycles done, run id) of an earlier run, from its events."""
    rd = open_run(run)
    done = [e for e in read_events(rd.source_mcap) if e["kind"] == "step_end"]
    finished = [e["data"] for e in done if e["data"].get("status") == "done"]
    nxt = max((d["index"] for d in finished), default=-1) + 1
    cycles = max((float(d.get("cycles_total", 0.0)) for d in finished), default=0.0)
    return nxt, cycles, rd.id


def resume_at(
    plan: tuple[PlannedStep, ...], run: str | Path | None
) -> tuple[int, float, str | None]:
    """Where ``plan`` starts: (first step, cycles done, run resumed) when it continues the run
    ``run`` (step 0, none, None without it). Refused where every step is done, or where the
    first step not done does not start at rest."""
    if run is None:
        return 0, 0.0, None
    first, cycles, run_id = resume_point(run)
    if first >= len(plan):
        raise RigdaqError(f"{run}: every step of the sequence is already done")
    if plan[first].start != 0.0:
        raise RigdaqError(f"cannot resume at step {first}: it does not start at rest")
    return first, cycles, run_id
