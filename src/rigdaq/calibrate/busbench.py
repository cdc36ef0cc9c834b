"""The calibration bench on a real bus: the hardware path of ``rigdaq calibrate``.

The calibration rig's actuator gets FORCE_SETPOINT frames in real time from the setpoint sender
(:func:`rigdaq.bus.sender.open_sender`: its own process, fed through shared memory, so no GIL
holder here delays a frame), the cell and the reference come back through the live acquisition
(:class:`rigdaq.bus.acquire.Acquisition`). It is the path a lab uses against the real bench, and
the one ``rigdaq emulate rigs/calibration.yaml --cell CELL`` serves from another process.

The safety rules are the leg rig's (README, safety model):

- one new value per setpoint period while a phase runs, in run mode; only those values advance
  the counter, at most ``buffer`` seconds of them wait, so a stalled rigdaq freezes the counter
  and the actuator trips on its counter watchdog; the heartbeat stops with the sender (a killed
  rigdaq trips the actuator on its heartbeat watchdog);
- every phase ends in hold (the next phase switches to run again), so the pause while the
  procedure evaluates a phase is a hold, never a counter trip;
- live checks on every sample: the actuator's tripped and ready bits, the rig's force limits
  (``limits.force``) on the reference; a gap or an incomplete sample (a lost frame) fails the
  phase; a rig silent for ``link_timeout`` fails it (an emulator or amplifier that died);
- :meth:`BusBench.close`, whatever ended the session, ramps the force to zero in stop mode at
  ``RAMP_RATE``, sends ``HOLD_FRAMES`` hold frames and only then stops the sender: the link ends
  in hold (the actuator is released, not tripped).

Every frame sent and received goes to ``sink`` (the run's recorder), as on the virtual bench.
A phase's samples are the first ``len(command)`` samples that arrived after its first setpoint
was queued, where ``command`` is the phase's command with its last value held ``link_timeout``
longer: the phases start at rest, so the samples of link latency at its head are at zero, and
the held tail keeps the phase's own end (the load back off) in the window whatever the latency
up to the link timeout (a rig later than that fails the session anyway).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.sender import SetpointProcess, open_sender
from rigdaq.bus.setpoint import MODE_HOLD, MODE_RUN, MODE_STOP
from rigdaq.calibrate.bench import phase_data, reference_overload_column
from rigdaq.calibrate.phases import Phase, PhaseData
from rigdaq.config.calrig import CalibrationRig
from rigdaq.config.can import on_channel
from rigdaq.errors import BusError, CalibrationError
from rigdaq.sequence.drivers import horizon

FrameSink = Callable[[str, Any, str], object]

HOLD_FRAMES = 5
"""Hold frames sent at the end of a session, before the sender stops."""
RAMP_RATE = 10_000.0
"""[N/s] of the ramp to zero force when a session ends under load (an error, Ctrl-C)."""
LINK_TIMEOUT = 0.5
"""[s] without any sample from the rig before the session fails (at least 25 sample periods)."""
START_TIMEOUT = 3.0
"""[s] for the first sample (at least 60 sample periods)."""


class BusBench:
    """A calibration session on the rig's bus (see the module docstring).

    Parameters
    ----------
    calrig : CalibrationRig
        The calibration rig file (its ``can`` section, force limits).
    interface, channel : str, optional
        Move the rig's bus (``socketcan`` / ``can0``, ``udp_multicast`` / a group).
    sink : callable, optional
        ``sink(bus, frames, direction)`` gets every frame (the recorder's ``put_frames``).
    buffer : float
        [s] of setpoints that may wait in the sender (how soon a stall freezes the counter).
    link_timeout : float
        [s] of silence from the rig that fails the session.
    """

    def __init__(
        self,
        calrig: CalibrationRig,
        *,
        interface: str | None = None,
        channel: str | None = None,
        sink: FrameSink | None = None,
        buffer: float = 0.08,
        link_timeout: float = LINK_TIMEOUT,
    ) -> None:
        self.config = on_channel(calrig.can, interface, channel)
        sp = self.config.setpoint
        self.bus_name = sp.bus
        self.rate = self.config.sample_rate
        self.setpoint_rate = sp.rate
        self.force_limits = calrig.force_limits
        self.sink = sink
        self.link_timeout = max(link_timeout, 25.0 / self.rate)
        self.start_timeout = max(START_TIMEOUT, 60.0 / self.rate)
        self.overload_column = reference_overload_column(self.config)
        fb = next(c for c in self.config.channels if c.name == "actuator_force").message
        self._tripped, self._ready = f"{fb}.tripped", f"{fb}.ready"
        self._last = 0.0
        self._heard = time.monotonic()
        self._started = False
        self.acquisition: Acquisition | None = None
        self.sender: SetpointProcess | None = None
        try:
            self.acquisition = Acquisition(self.config, horizon=horizon(self.config)).start()
            self.sender = open_sender(self.config, buffer, source=calrig.path).start()
        except BaseException:
            self.close()
            raise
        self.columns = self.acquisition.columns

    # --- the sender
    def _sender(self) -> SetpointProcess:
        sender = self.sender
        if sender is None or not sender.running:
            error = sender.error if sender is not None else None
            raise BusError(f"setpoint sender stopped: {error or 'closed'}")
        return sender

    def _put(self, value: float, mode: int) -> bool:
        if self._sender().put(value, mode):
            self._last = value
            return True
        return False

    # --- the acquisition
    def _pump(self) -> SampleBlock:
        """Record what was sent and received since the last call; the new samples, checked
        for trips, readiness and the force limits; BusError after ``link_timeout`` of
        silence."""
        acq = self.acquisition
        if acq is None or not acq.running:
            raise BusError("acquisition stopped" if acq else "acquisition closed")
        if self.sink is not None and self.sender is not None:
            self.sink(self.bus_name, self.sender.take_sent(), "tx")
        now = time.monotonic()  # silence is measured to the poll, not past a slow recorder
        got = acq.poll()
        if self.sink is not None:
            self.sink(self.bus_name, got.frames[self.bus_name], "rx")
        if len(got.samples):
            self._heard, self._started = now, True
            self._check(got.samples)
            return got.samples
        timeout = self.link_timeout if self._started else self.start_timeout
        if now - self._heard > timeout:
            raise BusError(
                f"no sample from the calibration rig for {now - self._heard:.2f} s (link "
                f"timeout {timeout:g} s): rig or emulator stopped, or the bus is down "
                f"({_health(acq)})"
            )
        return got.samples

    def _check(self, s: SampleBlock) -> None:
        tripped = np.nan_to_num(s.values.get(self._tripped, np.zeros(len(s)))) > 0
        if tripped.any():
            raise CalibrationError(
                "the calibration rig's actuator tripped (its watchdog saw the setpoint stream "
                "stop or freeze): the session is refused"
            )
        ready = s.values.get(self._ready)
        if ready is not None and (np.nan_to_num(ready, nan=1.0) < 1).any():
            raise CalibrationError(
                "the calibration rig's actuator is not ready (interlock open?): the session is "
                "refused"
            )
        ref = s["reference"]
        lo, hi = self.force_limits
        beyond = (ref < lo) | (ref > hi)
        if beyond.any():
            f = float(ref[np.flatnonzero(beyond)[0]])
            raise CalibrationError(
                f"reference force {f:.0f} N beyond the rig's force limits [{lo:.0f}, "
                f"{hi:.0f}] N: the session is stopped"
            )

    # --- a phase
    def _values(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """The phase's command at the setpoint rate (the same samples where the rates agree)."""
        if self.setpoint_rate == self.rate:
            return command
        t = np.arange(0.0, command.size / self.rate, 1.0 / self.setpoint_rate)
        return np.interp(t, np.arange(command.size) / self.rate, command)

    def drive(self, phase: Phase) -> PhaseData:
        """Run one phase in real time and end it in hold; the samples it produced (the phase's
        command held ``link_timeout`` longer at its last value, see the module docstring)."""
        self._pump()  # what arrived in the pause before it is recorded, and dropped here
        command = np.asarray(phase.command, dtype=float)
        tail = np.full(
            int(np.ceil(self.link_timeout * self.rate)), command[-1] if command.size else 0
        )
        phase = dataclasses.replace(phase, command=np.concatenate([command, tail]))
        values = self._values(phase.command)
        n = phase.command.size
        period = 1.0 / self.setpoint_rate
        t0 = time.time()
        i, taken, held = 0, 0, False
        blocks: list[SampleBlock] = []
        while taken < n:
            while i < values.size and self._put(float(values[i]), MODE_RUN):
                i += 1
            if i == values.size and not held:
                held = self._put(float(values[-1]), MODE_HOLD)
            s = self._pump()
            mine = s.take(s.arrival >= t0 - 0.5 * period).take(slice(0, n - taken))
            blocks.append(mine)
            taken += len(mine)
            time.sleep(period / 2)
        while not held:
            held = self._put(float(values[-1]), MODE_HOLD)
            time.sleep(period / 2)
        samples = SampleBlock.concatenate(blocks, self.columns)
        self._complete(phase, samples)
        return phase_data(phase, samples, self.overload_column)

    def _complete(self, phase: Phase, s: SampleBlock) -> None:
        """A gap or an incomplete sample fails the phase: nothing is fitted on lost frames."""
        gaps = int(np.count_nonzero(np.diff(s.sample) != 1)) if len(s) > 1 else 0
        lost = int(np.count_nonzero(~s.complete))
        if gaps or lost:
            acq = self.acquisition
            raise BusError(
                f"phase {phase.name}: {lost} of {len(s)} samples incomplete, {gaps} gaps in the "
                f"sample numbers ({_health(acq)})"
            )

    # --- the end
    def _stop_ramp(self) -> None:
        """Ramp to zero force in stop mode, then hold; wait until it is out."""
        sender = self.sender
        if sender is None or not sender.running:
            return
        n = int(abs(self._last) / RAMP_RATE * self.setpoint_rate)
        ramp = np.linspace(self._last, 0.0, n + 1)[1:] if n else np.zeros(0)
        frames = [(float(v), MODE_STOP) for v in ramp] + [(0.0, MODE_HOLD)] * HOLD_FRAMES
        deadline = time.monotonic() + 2.0 + 4 * len(frames) * sender.period
        queued = 0
        while queued < len(frames) and sender.running and time.monotonic() < deadline:
            if sender.put(*frames[queued]):
                queued += 1
            else:
                time.sleep(sender.period / 2)
        while sender.pending and sender.running and time.monotonic() < deadline:
            time.sleep(sender.period)
        time.sleep(sender.period)  # the last one goes out

    def close(self) -> None:
        """End the session in hold (see the module docstring) and stop; idempotent."""
        try:
            self._stop_ramp()
        finally:
            sender, self.sender = self.sender, None
            acq, self.acquisition = self.acquisition, None
            if sender is not None:
                if self.sink is not None:
                    self.sink(self.bus_name, sender.take_sent(), "tx")
                sender.stop()
            if acq is not None:
                acq.stop()
                if self.sink is not None:
                    self.sink(self.bus_name, acq.poll(flush=True).frames[self.bus_name], "rx")

    def __enter__(self) -> BusBench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _health(acq: Acquisition | None) -> str:
    """The link health in one phrase, for an error message."""
    if acq is None:
        return "acquisition closed"
    h = acq.health
    causes = ", ".join(f"{k} {v}" for k, v in h.lost_by_cause.items() if v) or "none"
    return f"frames lost {h.frames_lost}: {causes}"
