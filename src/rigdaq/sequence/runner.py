"""The step runner: executes a plan on a driver, records it, watches the limits, stops safely.

Only the runner moves the actuator (through its driver). Every run ends with a stop record and
an exit status (:mod:`rigdaq.sequence.stop`): ``success``, ``abort`` (a limit, Ctrl-C, a
recording fault: the setpoint was ramped back to the start position) or ``fail`` (the bus was
lost: nothing can be commanded, the actuator trips on the missing heartbeat, which is the safe
state). The data is kept in every case: the MCAP is the source of truth and the HDF5 is
finished or re-derivable.

The runner reports only through documents and data records
(:mod:`rigdaq.sequence.records`): one :class:`~rigdaq.sequence.records.Data` per poll, made by
the data path (:mod:`rigdaq.sequence.datapath`), and a document for everything else. The
recording, the live limits and the progress display subscribe
(:mod:`rigdaq.sequence.subscribers`), and more can be given (``subscribers``: the terminal line
and Foxglove in ``rigdaq run``).

These are software limits on top of the rig's hardware interlock, never instead of it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.pipeline import ConvertedBlock
from rigdaq.bus.setpoint import MODE_HOLD as HOLD
from rigdaq.bus.setpoint import MODE_RUN as RUN
from rigdaq.bus.setpoint import MODE_STOP as STOP
from rigdaq.config.rig import Rig
from rigdaq.config.sequence import SequenceConfig
from rigdaq.devices import Driver
from rigdaq.errors import RecordingError, RigdaqError
from rigdaq.record.live import LiveRecording
from rigdaq.record.run import RunDir
from rigdaq.sequence.datapath import DataPath
from rigdaq.sequence.limits import Action, LimitMonitor, limits_for
from rigdaq.sequence.plan import PlannedStep, build_plan, check_plan, resume_at, signal_cycles
from rigdaq.sequence.records import (
    Data,
    Document,
    LimitBreach,
    Progress,
    RampDown,
    Resume,
    RunAbort,
    RunStart,
    RunStop,
    StepEnd,
    StepStart,
    Subscriber,
)
from rigdaq.sequence.stop import StopRun, outcome, ramp_back, stop_safely
from rigdaq.sequence.subscribers import LimitSubscriber, ProgressSubscriber, RecordingSubscriber
from rigdaq.signals import SignalLibrary

CHUNK = 0.1
"""[s] of setpoints sent between two polls (limit reaction time is about this)."""
HOLD_TIMEOUT = 10.0
"""[s] a hold that does not clear within this becomes a stop."""


@dataclass
class RunResult:
    """How a run ended and where its files are."""

    run: RunDir
    status: str  # success, abort, fail
    reason: str
    steps_done: list[int]
    zero_drift: list[dict[str, Any]]
    breaches: list[dict[str, Any]]
    link_health: dict[str, Any]
    samples: int
    cycles: float
    resumed_from: str | None = None
    converted: list[ConvertedBlock] = field(default_factory=list, repr=False)


class Runner:
    """Run one sequence on one driver (see the module docstring)."""

    def __init__(
        self,
        rig: Rig,
        sequence: SequenceConfig,
        driver: Driver,
        *,
        root: str | Path = "recordings",
        library: SignalLibrary | None = None,
        signals_file: str | Path | None = None,
        progress: Callable[[Progress], None] | None = None,
        resume: str | Path | None = None,
        keep_converted: bool = False,
        hold_timeout: float = HOLD_TIMEOUT,
        subscribers: Iterable[Subscriber] = (),
    ) -> None:
        self.rig, self.sequence, self.driver = rig, sequence, driver
        self.rate = rig.can.setpoint.rate
        self.plan = build_plan(sequence, self.rate, library)
        check_plan(self.plan, rig.limits)
        self.first, self.cycles, self.resumed_from = resume_at(self.plan, resume)
        nodes = tuple(n.name for b in rig.can.buses for n in b.canopen)
        self.monitor = LimitMonitor(limits_for(rig, nodes))
        self.hold_timeout = hold_timeout
        self.path = DataPath(rig, driver, self.rate, keep_converted=keep_converted)
        self.recording = LiveRecording(
            rig, driver.columns, root, sequence=sequence.path, signals=signals_file
        )
        self.position = 0.0
        self._t_run = 0.0
        self._run_duration = sum(s.duration for s in self.plan[self.first :])
        self._breaches_seen = 0
        self._step: PlannedStep | None = None
        self.subscribers: list[Subscriber] = [
            RecordingSubscriber(self.recording),
            LimitSubscriber(self.monitor, rig.cells, nodes),
            *([] if progress is None else [ProgressSubscriber(progress)]),
            *subscribers,
        ]

    def emit(self, doc: Document, *, stopping: bool = False) -> None:
        """Hand ``doc`` to every subscriber in order. While the run stops (``stopping``), a
        subscriber's RecordingError is not allowed to keep the document from the others."""
        for sub in self.subscribers:
            if stopping:
                with contextlib.suppress(RecordingError):
                    sub.document(doc)
            else:
                sub.document(doc)

    def publish(self, rec: Data) -> None:
        """Hand one poll's data to every subscriber in order."""
        for sub in self.subscribers:
            sub.data(rec)

    # --- one chunk
    def _chunk(self, x: NDArray[np.float64], mode: int) -> Action:
        """Command ``x`` in ``mode``, publish the poll; the limits' action after it."""
        rec = self.path.step(x, mode)
        self.publish(rec)
        for fault in self.path.new_faults(rec):
            self.emit(fault)
        for b in self.monitor.breaches[self._breaches_seen :]:
            self.emit(LimitBreach(b.limit, b.channel, b.value, b.action.name.lower(), b.time))
        self._breaches_seen = len(self.monitor.breaches)
        return self.monitor.action

    def _show(self, step: PlannedStep, t_step: float) -> None:
        m = self.monitor
        p = (self._t_run, self._run_duration, m.action, m.reason(), self.path.samples)
        self.emit(Progress(step, len(self.plan), t_step, step.duration, *p))

    # --- the step loop
    def _stop_reason(self) -> str:
        faults = [f"CANopen node {n}: {why}" for n, why in self.path.node_faults.items()]
        return "; ".join([self.monitor.reason(), *faults])

    def _run_step(self, step: PlannedStep) -> None:
        c = max(1, round(CHUNK * self.rate))
        x = step.setpoints
        i, held = 0, 0.0
        self.path.start_step()
        while i < x.size:
            if self.monitor.action is Action.HOLD:
                if held >= self.hold_timeout:
                    raise StopRun(
                        f"hold did not clear within {self.hold_timeout:g} s: "
                        f"{self.monitor.reason()}"
                    )
                action = self._chunk(np.full(c, self.position), HOLD)
                held += c / self.rate
            else:
                part = x[i : i + c]
                action = self._chunk(part, RUN)
                self.position = float(part[-1])
                i += part.size
                self._t_run += part.size / self.rate
            if action is Action.STOP:
                raise StopRun(self._stop_reason())
            self._show(step, i / self.rate)
        self.recording.check()

    def _after_step(self, step: PlannedStep) -> None:
        if step.kind == "tare":
            self.emit(self.path.tare())
        elif step.kind == "zero-check" and (check := self.path.zero_check(step.label)):
            self.emit(check)
        if step.kind == "signal":
            self.cycles += signal_cycles(step)

    def _steps(self, done: list[int]) -> None:
        if self.resumed_from:
            self.emit(Resume(self.resumed_from, self.first, self.cycles))
        self.emit(RunStart(self.recording.run.id, len(self.plan), self.first, self._run_duration))
        for step in self.plan[self.first :]:
            last = self.path.last_sample
            self.emit(
                StepStart(step.index, step.label, step.kind, None if last is None else last + 1)
            )
            self._step = step
            self._run_step(step)
            self._after_step(step)
            self.emit(StepEnd(step.index, "done", "", self.path.last_sample, self.cycles))
            done.append(step.index)
            self._step = None

    # --- the stop
    def _ramp_down(self, reason: str) -> None:
        """Ramp the setpoint back to the plan's start position (mode STOP), still recording."""
        target = self.plan[0].start
        x = ramp_back(self.position, target, self.rate)
        self.emit(RampDown(target, reason))
        c = max(1, round(CHUNK * self.rate))
        for i in range(0, x.size, c):
            self.publish(self.path.step(x[i : i + c], STOP))
        self.position = target

    def _hold_at_end(self) -> None:
        """Switch the actuator to hold at the last position before the files are finished
        (finishing takes longer than the counter timeout); every run leaves it in hold. The
        switch adds no sample to the run (its steps end where the last step ended)."""
        self.driver.advance(np.full(1, self.position), HOLD)

    def _stop(self, status: str, reason: str, done: list[int]) -> tuple[str, str]:
        """End the step that was running, ramp down (after anything but success), hold, and
        write the stop record; the status and reason after."""
        step = self._step
        if step is not None:
            ended = "aborted" if status == "abort" else "failed"
            self.emit(StepEnd(step.index, ended, reason, self.path.last_sample), stopping=True)
        if status == "abort":
            self.emit(RunAbort(reason), stopping=True)
        actions: list[tuple[str, Callable[[], None]]] = [("final hold", self._hold_at_end)]
        if status != "success":
            actions.insert(0, ("ramp-down", lambda: self._ramp_down(reason)))
        status, reason = stop_safely(status, reason, actions)
        self.emit(RunStop(status, reason, len(done)), stopping=True)
        return status, reason

    # --- the run
    def run(self) -> RunResult:
        """Run the plan; whatever is raised, stop safely, write the stop record, finish files.

        Exit status ``success``; ``abort`` (a limit, Ctrl-C, a recording fault, any other
        rigdaq error); ``fail`` (the bus was lost, or an unexpected exception, which is raised
        again once the files are finished).
        """
        status, reason = "success", ""
        done: list[int] = []
        unexpected: Exception | None = None
        try:
            self._steps(done)
        except (Exception, KeyboardInterrupt) as exc:  # the guaranteed stop
            status, reason = outcome(exc)
            if not isinstance(exc, StopRun | KeyboardInterrupt | RigdaqError):
                unexpected = exc  # raised again below, after the files
        status, reason = self._stop(status, reason, done)
        health = self.driver.health()
        health["recorder"] = self.recording.stats().as_dict()
        run = self.recording.run
        try:
            run = self.recording.finish(health)
        except RecordingError as exc:
            reason = f"{reason}; {exc}" if reason else str(exc)
            status = "abort" if status == "success" else status
        if unexpected is not None:
            raise unexpected
        return self._result(run, status, reason, done, health)

    def _result(
        self, run: RunDir, status: str, reason: str, done: list[int], health: dict[str, Any]
    ) -> RunResult:
        breaches = [b.__dict__ | {"action": b.action.name.lower()} for b in self.monitor.breaches]
        return RunResult(
            run=run,
            status=status,
            reason=reason,
            steps_done=done,
            zero_drift=self.path.drift,
            breaches=breaches,
            link_health=health,
            samples=self.path.samples,
            cycles=self.cycles,
            resumed_from=self.resumed_from,
            converted=self.path.converted,
        )
