"""Simulated actuator servo: setpoint following with lag and rate limit, watchdogs, feedback frames.

Two parts. :class:`Servo` is a pure stepping model with no bus: it is told each received setpoint
(with the time it arrived) and advanced one sample at a time. :class:`ActuatorNode` is its face on
the bus: it decodes SETPOINT frames and encodes ACTUATOR_FB frames with the DBC (docs/bus.md,
"Frame layout").

Servo behaviour, as a servo-hydraulic controller (the thesis's Schenck Hydropulse) behaves:

- **mode** (from the SETPOINT frame): 0 hold (keep the current position, ignore the command),
  1 run (follow ``disp_cmd``), 2 stop/ramp-down (follow ``disp_cmd``, which rigdaq ramps to rest;
  the counter watchdog is off so a finished ramp may stop producing new setpoints).
- **heartbeat watchdog**: armed by the first SETPOINT frame; while the servo follows rigdaq (run
  or stop mode), if the heartbeat byte has not changed for ``heartbeat_timeout`` (50 ms) the
  servo trips. This catches a dead rigdaq process. In hold the servo holds its position on its
  own loop and follows nothing, so a link that falls silent after a hold frame *releases* the
  servo (``released``; the watchdogs disarm, the next frame re-arms them) instead of tripping:
  that is how a run ends (rigdaq sends hold, then stops sending).
- **counter watchdog**: in run mode, if the setpoint counter has not advanced for
  ``counter_timeout`` the servo trips. This catches a hung control loop whose frames keep being
  repeated (the kernel broadcast manager repeats the last frame, heartbeat included).
- **trip**: safe hold at the position where it tripped; the ``tripped`` bit is set and latches
  until rigdaq re-arms by sending a hold frame (mode 0) with a live heartbeat, or :meth:`reset`.
  Re-arming never moves the rig: hold keeps the current position.
- **interlock**: while open the servo holds its position and is not ready.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
from numpy.typing import ArrayLike

from rigdaq.bus.setpoint import Mode, Setpoint, SetpointCodec
from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.truth import ActuatorTruth

__all__ = ["HOLD", "RUN", "STOP", "ActuatorNode", "Servo", "ServoStatus", "Setpoint"]

HOLD, RUN, STOP = Mode.HOLD, Mode.RUN, Mode.STOP
SERVO_MODES = tuple(Mode)
_EPS = 1e-9  # sample times are k / rate; keep "later than 50 ms" from flickering on rounding


@dataclass
class ServoStatus:
    """The status bits the servo reports, and why it tripped (None while not tripped)."""

    ready: bool
    interlock: bool
    tripped: bool
    trip_reason: str | None


class Servo:
    """First-order servo with a rate limit and setpoint watchdogs (pure stepping model).

    Parameters
    ----------
    params : ActuatorTruth
        Time constant, rate limit, stroke and watchdog times (rigdaq.config.truth).
    sample_rate : float
        Step rate [Hz] of :meth:`step`.
    position : float
        Initial position [m].

    Notes
    -----
    Each step moves the position x towards the target c by the exact response of
    dx/dt = (c - x) / tau over one sample with c held, dx = a (c - x) with a = 1 - exp(-dt/tau),
    clipped to the rate limit |dx| <= v_max dt and then to the stroke. Following a ramp of rate
    r < v_max (one setpoint per sample), the lag c - x settles to e = r dt (1 - a) / a, about
    r (tau - dt/2); faster ramps move at v_max.
    """

    def __init__(self, params: ActuatorTruth, sample_rate: float, position: float = 0.0) -> None:
        if not sample_rate > 0:
            raise ValueError(f"sample_rate must be > 0 Hz, got {sample_rate}")
        self.params = params
        self.dt = 1.0 / float(sample_rate)
        self._alpha = 1.0 - math.exp(-self.dt / params.time_constant)
        self._max_step = params.rate_limit * self.dt
        self.position = float(position)
        self.target = self.position
        self.mode: int = HOLD
        self.tripped = False
        self.trip_reason: str | None = None
        self.trips = 0
        self.last_trip_reason: str | None = None  # kept after a re-arm
        self.interlock_open = False
        self.releases = 0
        self._armed = False
        self._heartbeat = -1
        self._counter = -1
        self._t_heartbeat = 0.0
        self._t_counter = 0.0

    @property
    def status(self) -> ServoStatus:
        """Ready / interlock / tripped bits as sent in ACTUATOR_FB."""
        return ServoStatus(
            ready=not self.tripped and not self.interlock_open,
            interlock=self.interlock_open,
            tripped=self.tripped,
            trip_reason=self.trip_reason,
        )

    def receive(self, setpoint: Setpoint, t: float) -> None:
        """Take a SETPOINT frame that arrived at time ``t`` [s]."""
        beat = setpoint.heartbeat != self._heartbeat or not self._armed
        if beat:
            self._heartbeat, self._t_heartbeat = setpoint.heartbeat, t
        if setpoint.counter != self._counter or not self._armed:
            self._counter, self._t_counter = setpoint.counter, t
        self._armed = True
        if self.tripped:
            if setpoint.mode == HOLD and beat:
                self._rearm()
            return
        self._set_mode(setpoint.mode, t)
        if self.mode != HOLD and not self.interlock_open:
            lo, hi = self.params.stroke
            self.target = min(max(setpoint.displacement, lo), hi)

    def step(self, t: float) -> float:
        """Check the watchdogs at time ``t`` [s], then advance one sample; returns the position."""
        self._watch(t)
        delta = self._alpha * (self.target - self.position)
        delta = min(max(delta, -self._max_step), self._max_step)
        lo, hi = self.params.stroke
        self.position = min(max(self.position + delta, lo), hi)
        return self.position

    @property
    def bits(self) -> tuple[int, int, int]:
        """The (ready, interlock, tripped) bits of ACTUATOR_FB."""
        s = self.status
        return int(s.ready), int(s.interlock), int(s.tripped)

    def set_interlock(self, open_: bool) -> None:
        """Open (True) or close the interlock; while open the servo holds its position."""
        self.interlock_open = bool(open_)
        if self.interlock_open:
            self.target = self.position

    def reset(self) -> None:
        """Operator reset: clear a trip and hold the current position."""
        self._rearm()

    def _set_mode(self, mode: int, t: float) -> None:
        if mode not in SERVO_MODES:
            mode = HOLD
        if mode == HOLD and self.mode != HOLD:
            self.target = self.position
        if mode == RUN and self.mode != RUN:
            self._t_counter = t
        self.mode = mode

    @property
    def released(self) -> bool:
        """The link fell silent in hold: the watchdogs are disarmed until the next frame."""
        return self.releases > 0 and not self._armed

    def _watch(self, t: float) -> None:
        if not self._armed or self.tripped:
            return
        if t - self._t_heartbeat > self.params.heartbeat_timeout + _EPS:
            if self.mode == HOLD:
                self._armed = False
                self.releases += 1
            else:
                self._trip("heartbeat")
        elif self.mode == RUN and t - self._t_counter > self.params.counter_timeout + _EPS:
            self._trip("counter")

    def _trip(self, reason: str) -> None:
        self.tripped, self.trip_reason = True, reason
        self.last_trip_reason = reason
        self.trips += 1
        self.target = self.position

    def _rearm(self) -> None:
        self.tripped, self.trip_reason = False, None
        self.mode = HOLD
        self.target = self.position


class ActuatorNode:
    """The actuator on the bus: SETPOINT frames in, ACTUATOR_FB frames out (docs/bus.md layout).

    Parameters
    ----------
    dbc : str, Path or BlockDecoder
        The rig's DBC file (``rigs/rigdaq.dbc``).
    setpoint_message, feedback_message : str
        DBC names of the two messages.
    """

    def __init__(
        self,
        dbc: str | Path | BlockDecoder,
        setpoint_message: str = "SETPOINT",
        feedback_message: str = "ACTUATOR_FB",
    ) -> None:
        self.decoder = dbc if isinstance(dbc, BlockDecoder) else BlockDecoder(dbc)
        self.encoder = BlockEncoder(self.decoder.db)
        self.codec = SetpointCodec(self.encoder, setpoint_message)
        self.setpoint = self.codec.layout
        self.feedback = self.decoder.message(feedback_message)

    def is_setpoint(self, msg: can.Message) -> bool:
        """A well-formed SETPOINT data frame (others are not the actuator's business)."""
        return self.codec.matches(msg)

    def decode(self, msg: can.Message) -> Setpoint:
        """Decode one SETPOINT frame."""
        return self.codec.decode(msg)

    def frames(
        self,
        counter: ArrayLike,
        displacement: ArrayLike,
        force: ArrayLike,
        bits: ArrayLike = (1, 0, 0),
        timestamps: ArrayLike | None = None,
    ) -> list[can.Message]:
        """ACTUATOR_FB frames, one per sample; values beyond the layout's range saturate.

        ``bits`` is (n, 3) or (3,): ready, interlock, tripped (see :meth:`Servo.bits`).
        """
        b = np.asarray(bits, dtype=np.int64)
        return self.encoder.encode_frames(
            self.feedback.name,
            {
                "displacement": displacement,
                "force": force,
                "counter": np.asarray(counter, dtype=np.int64) % 4096,
                "ready": b[..., 0],
                "interlock": b[..., 1],
                "tripped": b[..., 2],
            },
            timestamps=timestamps,
            saturate=True,
        )
