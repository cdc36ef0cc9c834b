"""The step runner: executes a plan on a driver, records it, watches the limits, stops safely.

Only the runner moves the actuator (through its driver). Every run ends with a stop record and
an exit status: ``success``, ``abort`` (a limit, Ctrl-C, a recording fault: the setpoint was
ramped back to the start position) or ``fail`` (the bus was lost: nothing can be commanded, the
actuator trips on the missing heartbeat, which is the safe state). The data is kept in every
case: the MCAP is the source of truth and the HDF5 is finished or re-derivable.

The runner reports only by emitting typed records (:mod:`rigdaq.sequence.records`: run start,
step start/end, tare, zero check, limit, ramp-down, abort, run stop) to its subscribers: the
recording, the live limits and the progress display subscribe, and more can be given
(``subscribers``).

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

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.pipeline import ConvertedBlock
from rigdaq.bus.setpoint import MODE_HOLD as HOLD
from rigdaq.bus.setpoint import MODE_RUN as RUN
from rigdaq.bus.setpoint import MODE_STOP as STOP
from rigdaq.config.rig import Rig
from rigdaq.config.sequence import SequenceConfig
from rigdaq.devices import Driver
from rigdaq.errors import BusError, RecordingError, RigdaqError
from rigdaq.record.live import LiveRecording
from rigdaq.record.mcap_reader import read_events
from rigdaq.record.run import RunDir, open_run
from rigdaq.sequence.limits import Action, LimitMonitor, rig_limits
from rigdaq.sequence.plan import PlannedStep, build_plan, check_plan
from rigdaq.sequence.records import (
    Chunk,
    LimitBreach,
    LimitSubscriber,
    Progress,
    ProgressSubscriber,
    RampDown,
    Record,
    RecordingSubscriber,
    Resume,
    RunAbort,
    RunStart,
    RunStop,
    StepEnd,
    StepStart,
    Subscriber,
    Tare,
    ZeroCheck,
)
from rigdaq.signals import SignalLibrary, smooth_steps

CHUNK = 0.1
"""[s] of setpoints sent between two polls (limit reaction time is about this)."""
RAMP_DOWN_SPEED = 0.02
"""[m/s] mean speed of the ramp back to the start position after a stop."""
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
        self._nodes = tuple(n.name for b in rig.can.buses for n in b.canopen)
        self._node_faults: dict[str, str] = {}
        self.rate = rig.can.setpoint.rate
        self.plan = build_plan(sequence, self.rate, library)
        check_plan(self.plan, rig.limits)
        self.first, self.cycles, self.resumed_from = 0, 0.0, None
        if resume is not None:
            self.first, self.cycles, self.resumed_from = resume_point(resume)
            if self.first >= len(self.plan):
                raise RigdaqError(f"{resume}: every step of the sequence is already done")
            if self.plan[self.first].start != 0.0:
                raise RigdaqError(f"cannot resume at step {self.first}: it does not start at rest")
        self.monitor = LimitMonitor(
            rig_limits(
                rig.cells,
                rig.limits.cell_force,
                rig.limits.spring_force,
                rig.limits.stroke,
                rig.limits.tracking_error,
                nodes=self._nodes,
            )
        )
        self.keep_converted = keep_converted
        self.hold_timeout = hold_timeout
        self.recording = LiveRecording(
            rig, driver.columns, root, sequence=sequence.path, signals=signals_file
        )
        self.position = 0.0
        self.samples = 0
        self.converted: list[ConvertedBlock] = []
        self._t_run = 0.0
        self._run_duration = sum(s.duration for s in self.plan[self.first :])
        self._step_samples: list[int] = []
        self._zero: dict[str, dict[str, NDArray[np.float64]]] = {}
        self._drift: list[dict[str, Any]] = []
        self._breaches_seen = 0
        self._lost_before = 0
        self._bus_off_before = 0
        self._last_sample: int | None = None
        self._step: PlannedStep | None = None
        self.subscribers: list[Subscriber] = [
            RecordingSubscriber(lambda: self.recording),
            LimitSubscriber(self.monitor),
            *([] if progress is None else [ProgressSubscriber(progress)]),
            *subscribers,
        ]

    def emit(self, record: Record, *, stopping: bool = False) -> None:
        """Hand ``record`` to every subscriber in order. While the run stops (``stopping``), a
        subscriber's RecordingError is not allowed to keep the record from the others."""
        for sub in self.subscribers:
            if stopping:
                with contextlib.suppress(RecordingError):
                    sub(record)
            else:
                sub(record)

    # --- one chunk
    def _channels(self, block: SampleBlock, conv: list[ConvertedBlock]) -> dict[str, NDArray]:
        force = np.concatenate([c.force for c in conv])
        ch: dict[str, NDArray] = {c: force[:, i] for i, c in enumerate(self.rig.cells)}
        disp = np.concatenate([c.displacement for c in conv])
        ch["displacement"] = disp
        ch["spring_force"] = np.concatenate([c.actuator_force for c in conv])
        cmd = self.driver.commanded(block)
        ch["tracking_error"] = np.abs(cmd[-disp.size :] - disp) if disp.size else disp
        for bit in ("interlock", "tripped"):
            col = f"ACTUATOR_FB.{bit}"
            v = block.values.get(col) if len(block) else None
            ch[bit] = (
                np.nan_to_num(v[-disp.size :])
                if v is not None and disp.size
                else np.zeros(disp.size)
            )
        lost, bus_off = self._link_news()
        ch["loss_rate"] = np.full(disp.size, lost / max(1, disp.size))
        ch["bus_off"] = np.full(disp.size, float(bus_off))
        if self._nodes:
            faults = self._canopen_news()
            for node in self._nodes:
                ch[f"canopen.{node}"] = np.full(disp.size, float(node in faults))
        return ch

    def _canopen_news(self) -> dict[str, str]:
        """The CANopen nodes faulted so far; each new fault recorded as an event."""
        nodes = self._health().get("canopen", {})
        for name, node in nodes.items():
            if node.get("fault") and name not in self._node_faults:
                self._node_faults[name] = node["fault"]
                self.recording.event(
                    "canopen",
                    f"CANopen node {name}: {node['fault']}",
                    node=name,
                    fault=node["fault"],
                )
        return self._node_faults

    def _link_news(self) -> tuple[int, int]:
        """Samples lost or incomplete, and bus-off events, since the last block."""
        snap = self._health()
        total = int(snap.get("samples_lost", 0)) + int(snap.get("samples_incomplete", 0))
        offs = sum(int(b.get("bus_off_events", 0)) for b in snap.get("buses", {}).values())
        new, self._lost_before = total - self._lost_before, total
        new_offs, self._bus_off_before = offs - self._bus_off_before, offs
        return max(0, new), max(0, new_offs)

    def _health(self) -> dict[str, Any]:
        acq = getattr(self.driver, "acquisition", None)
        return acq.health.snapshot() if acq is not None else {}

    def _record(self) -> tuple[SampleBlock, list[ConvertedBlock]]:
        got = self.driver.poll()
        sent = self.driver.sent()
        if sent:
            self.recording.sent(self.driver.config.setpoint.bus, sent)
        conv = self.recording.add(got.frames, got.samples)
        if len(got.samples):
            self._step_samples += [int(got.samples.sample[0]), int(got.samples.sample[-1])]
            self._last_sample = int(got.samples.sample[-1])
        n = sum(len(c) for c in conv)
        self.samples += n
        if self.keep_converted:
            self.converted += conv
        return got.samples, conv

    def _chunk(self, x: NDArray[np.float64], mode: int) -> Action:
        self.driver.advance(x, mode)
        block, conv = self._record()
        if conv and sum(len(c) for c in conv):
            t = block.sample.astype(float) / self.rate
            ch = self._channels(block, conv)
            n = ch["displacement"].size
            self.emit(Chunk(t[-n:] if n else t[:0], ch))
        for b in self.monitor.breaches[self._breaches_seen :]:
            action = b.action.name.lower()
            self.emit(LimitBreach(b.limit, b.channel, b.value, action, b.time))
        self._breaches_seen = len(self.monitor.breaches)
        return self.monitor.action

    def _show(self, step: PlannedStep, t_step: float) -> None:
        self.emit(
            Progress(
                step,
                len(self.plan),
                t_step,
                step.duration,
                self._t_run,
                self._run_duration,
                self.monitor.action,
                self.monitor.reason(),
                self.samples,
            )
        )

    # --- steps
    def _run_step(self, step: PlannedStep) -> None:
        c = max(1, round(CHUNK * self.rate))
        x = step.setpoints
        i, held = 0, 0.0
        self._step_samples = []
        while i < x.size:
            if self.monitor.action is Action.HOLD:
                if held >= self.hold_timeout:
                    raise _Stop(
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
                faults = [f"CANopen node {n}: {why}" for n, why in self._node_faults.items()]
                raise _Stop("; ".join([self.monitor.reason(), *faults]))
            self._show(step, i / self.rate)
        self.recording.check()

    def _window(self) -> tuple[int, int]:
        """Sample window of the step just run, without its first fifth (settling)."""
        if not self._step_samples:
            raise RecordingError("no samples arrived during the step")
        lo, hi = min(self._step_samples), max(self._step_samples) + 1
        return lo + (hi - lo) // 5, hi

    def _zero_check(self, step: PlannedStep) -> None:
        """Mean raw cell forces at rest before and after a signal; their difference is drift."""
        raw = self.recording.conversion.mean_raw(*self._window())
        key, signal = step.label.split()[2], step.label.split()[-1]
        z = self._zero.setdefault(signal, {})
        z[key] = raw
        if "before" in z and "after" in z:
            drift = {
                c: float(a - b)
                for c, a, b in zip(self.rig.cells, z["after"], z["before"], strict=True)
            }
            largest = max(map(abs, drift.values()))
            self._drift.append({"signal": signal, "drift": drift, "max_abs": largest})
            self.emit(ZeroCheck(signal, drift, largest))
            del self._zero[signal]

    def _after_step(self, step: PlannedStep) -> None:
        if step.kind == "tare":
            self.emit(Tare(*self._window()))
        elif step.kind == "zero-check":
            self._zero_check(step)
        if step.kind == "signal":
            self.cycles += signal_cycles(step)

    def _ramp_down(self, reason: str) -> None:
        """Ramp the setpoint back to the plan's start position (mode STOP), still recording."""
        target = self.plan[0].start
        dist = abs(self.position - target)
        duration = max(1.0, dist / RAMP_DOWN_SPEED)
        n = max(1, int(duration * self.rate))
        t = np.arange(1, n + 1) / self.rate
        x = smooth_steps(t, [0.0, n / self.rate], [self.position, target])
        self.emit(RampDown(target, reason))
        c = max(1, round(CHUNK * self.rate))
        for i in range(0, n, c):
            self.driver.advance(x[i : i + c], STOP)
            self._record()
        self.position = target

    def _hold_at_end(self) -> None:
        """Switch the actuator to hold at the last position before the files are finished
        (finishing takes longer than the counter timeout); every run leaves it in hold. The
        switch adds no sample to the run (its steps end where the last step ended)."""
        self.driver.advance(np.full(1, self.position), HOLD)

    def _stop_safely(self, status: str, reason: str) -> tuple[str, str]:
        """Ramp down (after anything but success), then hold; the status and reason after.

        What failed is added to the reason; a lost bus on the way makes the status ``fail``
        (the stop could not be commanded or seen); a second Ctrl-C only cuts the ramp short.
        """
        notes = []
        actions: list[tuple[str, Callable[[], None]]] = [("final hold", self._hold_at_end)]
        if status != "success":
            actions.insert(0, ("ramp-down", lambda: self._ramp_down(reason)))
        for name, action in actions:
            try:
                action()
            except BusError as exc:
                notes.append(f"{name} failed: {exc}")
                status = "fail"
                break
            except RecordingError as exc:
                notes.append(f"{name} failed: {exc}")
            except KeyboardInterrupt:
                notes.append(f"{name} interrupted (Ctrl-C)")
        return status, "; ".join([reason, *notes]) if notes else reason

    def _steps(self, done: list[int]) -> None:
        for step in self.plan[self.first :]:
            nxt = None if self._last_sample is None else self._last_sample + 1
            self.emit(StepStart(step.index, step.label, step.kind, nxt))
            self._step = step
            self._run_step(step)
            self._after_step(step)
            self.emit(StepEnd(step.index, "done", "", self._last_sample, self.cycles))
            done.append(step.index)
            self._step = None

    # --- the run
    def run(self) -> RunResult:
        """Run the plan; whatever is raised, stop safely, write the stop record, finish files.

        Exit status ``success``; ``abort`` (a limit, Ctrl-C, a recording fault, any other
        rigdaq error); ``fail`` (the bus was lost, or an unexpected exception, which is raised
        again once the files are finished).
        """
        status, reason = "success", ""
        done: list[int] = []
        rec = self.recording
        unexpected: Exception | None = None
        try:
            if self.resumed_from:
                self.emit(Resume(self.resumed_from, self.first, self.cycles))
            self.emit(RunStart(rec.run.id, len(self.plan), self.first, self._run_duration))
            self._steps(done)
        except _Stop as stop:
            status, reason = "abort", str(stop)
        except KeyboardInterrupt:
            status, reason = "abort", "interrupted (Ctrl-C)"
        except RecordingError as exc:
            status, reason = "abort", f"recording failed: {exc}"
        except BusError as exc:
            status, reason = "fail", f"bus lost: {exc}"
        except RigdaqError as exc:
            status, reason = "abort", f"{type(exc).__name__}: {exc}"
        except Exception as exc:  # the guaranteed stop: re-raised below, after the files
            status, reason, unexpected = "fail", f"{type(exc).__name__}: {exc}", exc
        step = self._step
        if step is not None:
            ended = "aborted" if status == "abort" else "failed"
            self.emit(StepEnd(step.index, ended, reason, self._last_sample), stopping=True)
        if status == "abort":
            self.emit(RunAbort(reason), stopping=True)
        status, reason = self._stop_safely(status, reason)
        self.emit(RunStop(status, reason, len(done)), stopping=True)
        health = self._health()
        health["recorder"] = rec.stats().as_dict()
        run = rec.run
        try:
            run = rec.finish(health)
        except RecordingError as exc:
            reason = f"{reason}; {exc}" if reason else str(exc)
            status = "abort" if status == "success" else status
        if unexpected is not None:
            raise unexpected
        return RunResult(
            run=run,
            status=status,
            reason=reason,
            steps_done=done,
            zero_drift=self._drift,
            breaches=[
                b.__dict__ | {"action": b.action.name.lower()} for b in self.monitor.breaches
            ],
            link_health=health,
            samples=self.samples,
            cycles=self.cycles,
            resumed_from=self.resumed_from,
            converted=self.converted,
        )


class _Stop(Exception):
    """Internal: a limit or a hold timeout asks for a safe stop."""
