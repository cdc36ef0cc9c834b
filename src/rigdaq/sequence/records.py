"""A run as a stream of typed records, and what subscribes to them (bluesky's documents model).

The runner emits one small frozen record per thing that happens (:data:`Record`) to every
subscriber in order; it calls nothing else to report. Subscribers:

- :class:`RecordingSubscriber` writes each record into the run's files (MCAP events, read back
  by ``rigdaq info`` and the HDF5 step table; the file format is unchanged);
- the live limits (:class:`rigdaq.sequence.limits.LimitMonitor` via :class:`LimitSubscriber`)
  take the :class:`Chunk` records, and the runner turns their new breaches into
  :class:`LimitBreach` records;
- a progress display is any callable taking :class:`Progress` (:class:`ProgressSubscriber`).

A subscriber that raises stops the run safely (the runner's guaranteed stop); nothing is
swallowed. Every run's last record is a :class:`RunStop` with its exit status.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from rigdaq.sequence.limits import Action, LimitMonitor

if TYPE_CHECKING:
    from rigdaq.record.live import LiveRecording
    from rigdaq.sequence.plan import PlannedStep

__all__ = [
    "Chunk",
    "LimitBreach",
    "LimitSubscriber",
    "Progress",
    "ProgressSubscriber",
    "RampDown",
    "Record",
    "RecordingSubscriber",
    "Resume",
    "RunAbort",
    "RunStart",
    "RunStop",
    "StepEnd",
    "StepStart",
    "Subscriber",
    "Tare",
    "ZeroCheck",
]


@dataclass(frozen=True)
class RunStart:
    """The run begins: its plan's size and where it starts."""

    run_id: str
    steps: int
    first_step: int
    duration: float


@dataclass(frozen=True)
class Resume:
    """The run continues ``run`` at step ``step`` with ``cycles`` load cycles already done."""

    run: str
    step: int
    cycles: float


@dataclass(frozen=True)
class StepStart:
    """A step begins (``sample``: the first sample number it commands, if known)."""

    index: int
    label: str
    kind: str
    sample: int | None


@dataclass(frozen=True)
class StepEnd:
    """A step ends: ``done``, ``aborted`` or ``failed``; ``sample`` its last sample number."""

    index: int
    status: str
    reason: str
    sample: int | None
    cycles_total: float | None = None


@dataclass(frozen=True)
class Chunk:
    """The converted channels of one chunk and their times [s] (what the limits watch)."""

    t: NDArray[np.float64]
    channels: Mapping[str, NDArray[Any]] = field(repr=False)


@dataclass(frozen=True)
class Tare:
    """Zero the cells over samples [start, stop) (the recording computes the offsets)."""

    start: int
    stop: int


@dataclass(frozen=True)
class ZeroCheck:
    """The drift of each cell's zero over signal ``signal`` [N], and its largest magnitude."""

    signal: str
    drift: Mapping[str, float]
    max_abs: float


@dataclass(frozen=True)
class LimitBreach:
    """A live limit became active."""

    limit: str
    channel: str
    value: float
    action: str
    time: float


@dataclass(frozen=True)
class RampDown:
    """The setpoint is ramped back to ``target`` [m] because of ``reason``."""

    target: float
    reason: str


@dataclass(frozen=True)
class RunAbort:
    """The run is being aborted (a limit, Ctrl-C, a recording fault, a refused value)."""

    reason: str


@dataclass(frozen=True)
class RunStop:
    """The run ended: exit status ``success``, ``abort`` or ``fail``, why, steps done."""

    exit_status: str
    reason: str
    steps_done: int


@dataclass(frozen=True)
class Progress:
    """What a progress display is told after every chunk."""

    step: PlannedStep
    steps: int
    step_time: float
    step_duration: float
    run_time: float
    run_duration: float
    action: Action
    reason: str
    samples: int


Record = (
    RunStart
    | Resume
    | StepStart
    | StepEnd
    | Chunk
    | Tare
    | ZeroCheck
    | LimitBreach
    | RampDown
    | RunAbort
    | RunStop
    | Progress
)


class Subscriber(Protocol):
    """Takes every record of a run, in order."""

    def __call__(self, record: Record) -> None: ...


class RecordingSubscriber:
    """Writes the records into the run's files (the events ``rigdaq info`` and the HDF5 read).

    ``recording`` is called for the run's LiveRecording each time, so a wrapper installed
    after the runner was built (the Foxglove tap) sees every event too.
    """

    def __init__(self, recording: Callable[[], LiveRecording]) -> None:
        self._recording = recording

    def __call__(self, record: Record) -> None:
        r = record
        rec = self._recording()
        if isinstance(r, StepStart):
            rec.step_start(r.index, r.label, r.kind, sample=r.sample)
        elif isinstance(r, StepEnd):
            rec.step_end(r.index, r.status, r.reason, sample=r.sample)
            if r.cycles_total is not None:
                rec.event("cycles", "", index=r.index, cycles_total=r.cycles_total)
        elif isinstance(r, Tare):
            rec.tare(r.start, r.stop)
        elif isinstance(r, ZeroCheck):
            rec.event(
                "zero_drift",
                f"zero drift over signal {r.signal}",
                signal=r.signal,
                drift=dict(r.drift),
                max_abs=r.max_abs,
            )
        elif isinstance(r, LimitBreach):
            rec.event(
                "limit",
                f"{r.limit}: {r.value:.6g} ({r.action})",
                limit=r.limit,
                channel=r.channel,
                value=r.value,
                action=r.action,
                time=r.time,
            )
        elif isinstance(r, Resume):
            rec.event(
                "resume",
                f"resumed from {r.run} at step {r.step}",
                run=r.run,
                step=r.step,
                cycles=r.cycles,
            )
        elif isinstance(r, RampDown):
            text = f"ramp to {r.target * 1e3:g} mm: {r.reason}"
            rec.event("ramp_down", text, reason=r.reason)
        elif isinstance(r, RunAbort):
            rec.event("abort", r.reason, reason=r.reason)
        elif isinstance(r, RunStop):
            rec.event(
                "stop",
                f"run {r.exit_status}",
                exit_status=r.exit_status,
                reason=r.reason,
                steps_done=r.steps_done,
            )


class LimitSubscriber:
    """Feeds the channels of every :class:`Chunk` to a :class:`LimitMonitor`."""

    def __init__(self, monitor: LimitMonitor) -> None:
        self.monitor = monitor

    def __call__(self, record: Record) -> None:
        r = record
        if isinstance(r, Chunk):
            self.monitor.update(r.t, r.channels)


class ProgressSubscriber:
    """Hands the :class:`Progress` records to a display callable (``rigdaq run``'s line)."""

    def __init__(self, show: Callable[[Progress], None]) -> None:
        self.show = show

    def __call__(self, record: Record) -> None:
        r = record
        if isinstance(r, Progress):
            self.show(r)
