"""The calibration bench on a real bus: the hardware path of ``rigdaq calibrate``.

The calibration rig's actuator gets FORCE_SETPOINT frames in real time and the cell and the
reference come back through the real-time link of the leg rig's driver
(:class:`rigdaq.bus.link.RealtimeLink`: the setpoint sender in its own process, the live
acquisition, the link's timeouts and its end in hold, written once for both). It is the path a
lab uses against the real bench, and the one ``rigdaq emulate rigs/calibration.yaml --cell
CELL`` serves from another process.

The safety rules are the leg rig's (README, safety model; the link's own in :mod:`rigdaq.bus.link`):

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
  ``RAMP_RATE``, sends hold frames and only then stops the sender: the link ends in hold (the
  actuator is released, not tripped).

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

from rigdaq.bus.acquire import AcquiredBlock
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.link import LINK_TIMEOUT, RealtimeLink
from rigdaq.bus.setpoint import MODE_HOLD, MODE_RUN
from rigdaq.calibrate.bench import phase_data, reference_overload_column
from rigdaq.calibrate.phases import Phase, PhaseData
from rigdaq.config.calrig import CalibrationRig
from rigdaq.config.can import on_channel
from rigdaq.errors import BusError, CalibrationError

FrameSink = Callable[[str, Any, str], object]

RAMP_RATE = 10_000.0
"""[N/s] of the ramp to zero force when a session ends under load (an error, Ctrl-C)."""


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
        self.overload_column = reference_overload_column(self.config)
        fb = next(c for c in self.config.channels if c.name == "actuator_force").message
        self._tripped, self._ready = f"{fb}.tripped", f"{fb}.ready"
        self.link: RealtimeLink | None = None
        self.link = RealtimeLink(
            self.config,
            buffer=buffer,
            link_timeout=link_timeout,
            source=calrig.path,
            name="calibration rig",
        ).start()
        self.link_timeout = self.link.link_timeout
        self.columns = self.link.columns

    def _link(self) -> RealtimeLink:
        if self.link is None:
            raise BusError("setpoint sender stopped: closed")
        return self.link

    def _put(self, value: float, mode: int) -> bool:
        return self._link().put(value, mode)

    # --- the acquisition
    def _record(self, got: AcquiredBlock) -> None:
        if self.sink is not None:
            self.sink(self.bus_name, got.frames[self.bus_name], "rx")

    def _pump(self) -> SampleBlock:
        """Record what was sent and received since the last call; the new samples, checked
        for trips, readiness and the force limits; BusError after the link's timeout of
        silence."""
        link = self._link()
        if self.sink is not None:
            self.sink(self.bus_name, link.sent(), "tx")
        got = link.poll(self._record)
        if len(got.samples):
            self._check(got.samples)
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
            raise BusError(
                f"phase {phase.name}: {lost} of {len(s)} samples incomplete, {gaps} gaps in the "
                f"sample numbers ({self._link().health()})"
            )

    # --- the end
    def close(self) -> None:
        """End the session in hold (see the module docstring) and stop; idempotent."""
        link, self.link = self.link, None
        if link is None:
            return
        sent, rest = link.close(RAMP_RATE, flush=True)
        if self.sink is not None:
            self.sink(self.bus_name, sent, "tx")
            if rest is not None:
                self.sink(self.bus_name, rest.frames[self.bus_name], "rx")

    def __enter__(self) -> BusBench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
