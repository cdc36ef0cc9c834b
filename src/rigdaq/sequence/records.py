"""A run as documents and data records, and the protocol of their subscribers (bluesky's
documents model).

The runner reports only through these. Per acquisition poll it publishes one frozen
:class:`Data` record (the frames received and sent, the aligned samples, their conversion, the
commanded setpoint and the link health), made in one place (:mod:`rigdaq.sequence.datapath`);
for everything else that happens it emits one frozen document (:data:`Document`: run start,
resume, step start/end, tare, zero check, limit breach, CANopen node fault, ramp-down, abort,
progress, and always last the run's :class:`RunStop` with its exit status).

A :class:`Subscriber` takes both (``document(doc)``, ``data(rec)``), in order. The recorder, the
live limits and the progress display are subscribers (:mod:`rigdaq.sequence.subscribers`), as
are ``rigdaq run``'s terminal line and Foxglove
(:class:`rigdaq.interchange.foxglove_live.FoxgloveRun`). :func:`run_events` is the one mapping
of documents to the run events the MCAP holds (``rigdaq info`` and the HDF5 step table read
them; the file format is unchanged). A subscriber that raises stops the run safely (the
runner's guaranteed stop); nothing is swallowed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.pipeline import ConvertedBlock
from rigdaq.canmodel.frames import Frames

if TYPE_CHECKING:
    from rigdaq.sequence.limits import Action
    from rigdaq.sequence.plan import PlannedStep

__all__ = [
    "Data",
    "Document",
    "LimitBreach",
    "NodeFault",
    "Progress",
    "RampDown",
    "Resume",
    "RunAbort",
    "RunStart",
    "RunStop",
    "StepEnd",
    "StepStart",
    "Subscriber",
    "Tare",
    "ZeroCheck",
    "run_events",
]


@dataclass(frozen=True)
class Data:
    """One acquisition poll, converted: what every data subscriber sees of it.

    ``mode`` is the setpoint mode of the values that preceded the poll (run, hold, or stop for
    the ramp-down); ``received`` the raw frames of each bus and ``sent`` the frames sent on
    ``sent_bus``; ``samples`` the aligned samples, ``t`` their times on the sample clock [s],
    ``converted`` their conversion row for row (None when no sample arrived) and
    ``commanded`` the setpoint in force at each [m]; ``health`` the link health so far.
    """

    mode: int
    received: Mapping[str, Frames] = field(repr=False)
    sent_bus: str
    sent: tuple[can.Message, ...] = field(repr=False)
    samples: SampleBlock = field(repr=False)
    t: NDArray[np.float64] = field(repr=False)
    converted: ConvertedBlock | None = field(repr=False)
    commanded: NDArray[np.float64] = field(repr=False)
    health: Mapping[str, Any] = field(repr=False)

    def __len__(self) -> int:
        return len(self.samples)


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
class Tare:
    """The cells were zeroed over samples [start, stop): ``offsets`` [N] per cell of
    ``cells``, subtracted from sample ``applies_from`` on."""

    start: int
    stop: int
    applies_from: int
    offsets: tuple[float, ...]
    cells: tuple[str, ...]

    def fields(self) -> dict[str, Any]:
        """The ``tare`` event's fields (what reprocessing replays)."""
        return {
            "sample_start": self.start,
            "sample_stop": self.stop,
            "applies_from": self.applies_from,
            "offsets": list(self.offsets),
            "cells": list(self.cells),
        }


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
class NodeFault:
    """A CANopen node faulted (an EMCY, its heartbeat lost, leaving OPERATIONAL)."""

    node: str
    fault: str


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


Document = (
    RunStart
    | Resume
    | StepStart
    | StepEnd
    | Tare
    | ZeroCheck
    | LimitBreach
    | NodeFault
    | RampDown
    | RunAbort
    | RunStop
    | Progress
)


class Subscriber:
    """Takes every document and every data record of a run, in order. Subclass it and
    override either (the other is ignored); any object with both methods will do."""

    def document(self, doc: Document) -> None:
        """One document (:data:`Document`)."""

    def data(self, rec: Data) -> None:
        """One poll's :class:`Data`."""


Event = tuple[str, str, dict[str, Any]]
"""A run event: kind, message, data (as ``FrameRecorder.put_event`` takes it)."""


def _step_events(doc: StepStart | StepEnd) -> list[Event]:
    at = {} if doc.sample is None else {"sample": int(doc.sample)}
    if isinstance(doc, StepStart):
        data = {"index": doc.index, "name": doc.label, "type": doc.kind, **at}
        return [("step_start", f"step {doc.index} {doc.label}", data)]
    data = {"index": doc.index, "status": doc.status, "reason": doc.reason, **at}
    out: list[Event] = [("step_end", f"step {doc.index} {doc.status}", data)]
    if doc.cycles_total is not None:
        out.append(("cycles", "", {"index": doc.index, "cycles_total": doc.cycles_total}))
    return out


def run_events(doc: Document) -> list[Event]:
    """The run events a document is recorded as (none for :class:`Progress` and
    :class:`RunStart`): the one mapping, used by the recorder and by Foxglove."""
    d = doc
    if isinstance(d, StepStart | StepEnd):
        return _step_events(d)
    if isinstance(d, Tare):
        return [("tare", "cells zeroed", d.fields())]
    if isinstance(d, ZeroCheck):
        text = f"zero drift over signal {d.signal}"
        return [("zero_drift", text, {"signal": d.signal, "drift": dict(d.drift),
                                      "max_abs": d.max_abs})]  # fmt: skip
    if isinstance(d, LimitBreach):
        text = f"{d.limit}: {d.value:.6g} ({d.action})"
        return [("limit", text, {"limit": d.limit, "channel": d.channel, "value": d.value,
                                 "action": d.action, "time": d.time})]  # fmt: skip
    if isinstance(d, NodeFault):
        text = f"CANopen node {d.node}: {d.fault}"
        return [("canopen", text, {"node": d.node, "fault": d.fault})]
    if isinstance(d, Resume):
        text = f"resumed from {d.run} at step {d.step}"
        return [("resume", text, {"run": d.run, "step": d.step, "cycles": d.cycles})]
    if isinstance(d, RampDown):
        return [("ramp_down", f"ramp to {d.target * 1e3:g} mm: {d.reason}", {"reason": d.reason})]
    if isinstance(d, RunAbort):
        return [("abort", d.reason, {"reason": d.reason})]
    if isinstance(d, RunStop):
        data = {"exit_status": d.exit_status, "reason": d.reason, "steps_done": d.steps_done}
        return [("stop", f"run {d.exit_status}", data)]
    return []
