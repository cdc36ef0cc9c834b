"""The virtual rig as a stand-alone process on any python-can bus (``rigdaq emulate``).

The rig file's simulation truth runs on its own real-time sample clock
(:class:`rigdaq.sim.rig.VirtualRig`) and speaks exactly the frames hardware would: SETPOINT in,
ACTUATOR_FB and the amplifiers' BRIDGE frames out, with the actuator's heartbeat and counter
watchdogs. It is a lab tool (rehearse a sequence, train an operator, check a rig file) and the
far end of the hardware-path tests.

Faults are given as ``KIND[:key=value,...]`` (times in seconds; ``at`` from the start of the
emulation, or from the signal for faults fired by SIGUSR1; ``for=0`` means for ever):

=================  ==========================================================================
``drops``          each device frame vanishes with ``probability`` (default 0.2)
``stall``          no frame at all (the device network falls silent)
``bus-off``        the controller's bus-off error frame, then ``for`` seconds of silence
``errors``         a burst of ``count`` protocol error frames (default 5)
``interlock``      the actuator's interlock opens (it holds; not ready) for ``for`` seconds
``amplifier-stop`` one amplifier (``amplifier=front|rear``) stops sending
=================  ==========================================================================

What the actuator does (trips and why, release, re-arm, interlock) is printed as one line each,
so an operator, or a test in another process, sees it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO

from rigdaq.errors import ConfigError
from rigdaq.sim.faults import BusOff, DropFrames, ErrorBurst, Fault, RandomDrops, Stall
from rigdaq.sim.rig import FRONT_MESSAGES, REAR_MESSAGES, VirtualRig

if TYPE_CHECKING:
    from rigdaq.config.rig import Rig

FAULT_KINDS = ("drops", "stall", "bus-off", "errors", "interlock", "amplifier-stop")
_KEYS = {"at", "for", "probability", "count", "amplifier"}
_FOREVER = 1 << 40  # samples: "for=0"
_AMPLIFIERS = {"front": FRONT_MESSAGES, "rear": REAR_MESSAGES}


@dataclass(frozen=True)
class Interlock:
    """The actuator's interlock is open in samples ``start`` .. ``start + samples - 1``."""

    start: int
    samples: int


@dataclass(frozen=True)
class FaultSpec:
    """A parsed ``--fault`` argument: kind, options, and its text for messages."""

    kind: str
    at: float
    duration: float
    options: dict[str, str]
    text: str

    def build(self, first_sample: int, rate: float) -> list[Fault | Interlock]:
        """The faults of this spec for a rig at ``rate`` [Hz], ``at`` counted from
        ``first_sample``."""
        start = first_sample + round(self.at * rate)
        n = round(self.duration * rate) if self.duration > 0 else _FOREVER
        o = self.options
        if self.kind == "drops":
            return [RandomDrops(self._float("probability", 0.2), start, n)]
        if self.kind == "stall":
            return [Stall(start, max(1, n))]
        if self.kind == "bus-off":
            return [BusOff(start, round(self.duration * rate))]
        if self.kind == "errors":
            return [ErrorBurst(start, int(self._float("count", 5)))]
        if self.kind == "interlock":
            return [Interlock(start, n)]
        amp = o.get("amplifier", "front")
        if amp not in _AMPLIFIERS:
            raise ConfigError("--fault", f"{self.text}: amplifier", amp, "front or rear")
        return [DropFrames(m, start, n) for m in _AMPLIFIERS[amp]]

    def _float(self, key: str, default: float) -> float:
        return float(self.options.get(key, default))


def parse_fault(text: str) -> FaultSpec:
    """``KIND[:key=value,...]`` -> FaultSpec (one-line ConfigError naming what is wrong)."""
    kind, _, rest = text.partition(":")
    if kind not in FAULT_KINDS:
        raise ConfigError("--fault", text, kind, "one of " + ", ".join(FAULT_KINDS))
    opts: dict[str, str] = {}
    for part in filter(None, rest.split(",")):
        key, eq, value = part.partition("=")
        if not eq or key not in _KEYS:
            raise ConfigError("--fault", text, part, "key=value with key in " + ", ".join(_KEYS))
        opts[key] = value
    try:
        at, duration = float(opts.pop("at", 0.0)), float(opts.pop("for", 0.0))
        for key in ("probability", "count"):
            if key in opts:
                float(opts[key])
    except ValueError:
        raise ConfigError(
            "--fault", text, rest, "numbers for at, for, probability, count"
        ) from None
    if at < 0 or duration < 0:
        raise ConfigError("--fault", text, rest, "at >= 0 and for >= 0 seconds")
    return FaultSpec(kind, at, duration, opts, text)


class Emulator:
    """A rig file's virtual twin on a python-can bus, on its own real-time clock.

    Parameters
    ----------
    rig : Rig
        The rig file; its ``simulation`` truth is run and its setpoint bus used, moved to
        ``interface`` / ``channel`` when given.
    faults : iterable of FaultSpec
        Faults on the schedule (``at`` from the start).
    on_signal : iterable of FaultSpec
        Faults fired by :meth:`fire` (``rigdaq emulate`` calls it on SIGUSR1).
    out : text stream, optional
        Where event lines go as they happen (flushed); they are kept in ``events`` too.
    """

    def __init__(
        self,
        rig: Rig,
        *,
        interface: str | None = None,
        channel: str | None = None,
        faults: Iterable[FaultSpec] = (),
        on_signal: Iterable[FaultSpec] = (),
        out: TextIO | None = None,
    ) -> None:
        from rigdaq.bus.open import open_bus
        from rigdaq.sim.loopback import on_channel
        from rigdaq.sim.truth import load_truth

        if rig.simulation is None:
            raise ConfigError(rig.path, "simulation", None, "a simulation file to emulate")
        first = rig.can.bus(rig.can.setpoint.bus)
        self.config = on_channel(rig.can, interface or first.interface, channel or first.channel)
        bus_cfg = self.config.bus(self.config.setpoint.bus)
        self.bus_cfg = bus_cfg
        self.rate = self.config.sample_rate
        self.on_signal = tuple(on_signal)
        self._out = out
        self._interlocks: list[Interlock] = []
        self._lock = threading.Lock()
        self.rig = VirtualRig(
            load_truth(rig.simulation),
            open_bus(bus_cfg),
            dbc=bus_cfg.dbc,
            sample_rate=self.rate,
            own_bus=True,
        )
        for spec in faults:
            self._add(spec, 0)
        self._state: tuple[object, ...] = ()
        self.events: list[str] = []

    def _add(self, spec: FaultSpec, first: int) -> None:
        for f in spec.build(first, self.rate):
            if isinstance(f, Interlock):
                with self._lock:
                    self._interlocks.append(f)
            else:
                self.rig.inject(f)

    def fire(self) -> None:
        """Inject the ``on_signal`` faults now (``at`` counted from this moment)."""
        now = self.rig.sample
        self.say(f"signal: injecting {', '.join(s.text for s in self.on_signal) or 'nothing'}")
        for spec in self.on_signal:
            self._add(spec, now)

    def say(self, text: str) -> None:
        """One event line, stamped with the emulation time."""
        line = f"emulate: t={self.rig.sample / self.rate:9.3f} s {text}"
        self.events.append(line)
        if self._out is not None:
            self._out.write(line + "\n")
            self._out.flush()

    def start(self) -> Emulator:
        """Start the sample clock, with real-time priority where permitted (a rig's devices
        keep their clock whatever else the machine runs)."""
        from rigdaq.bus.setpoint import REALTIME_PRIORITY

        self.rig.start(priority=REALTIME_PRIORITY)
        return self

    def watch(self) -> None:
        """Apply the interlock schedule and report what the actuator did since the last call."""
        servo = self.rig.servo
        k = self.rig.sample
        with self._lock:
            want = any(i.start <= k < i.start + i.samples for i in self._interlocks)
        if want != servo.interlock_open:
            servo.set_interlock(want)
        state = (servo.tripped, servo.trip_reason, servo.released, servo.interlock_open)
        if state != self._state:
            self._report(state)
            self._state = state
        if not self.rig.running and self.rig.error is not None:
            self.rig.stop()  # raises the BusError it died of

    def _report(self, state: tuple[object, ...]) -> None:
        tripped, reason, released, interlock = state
        old = self._state or (False, None, False, False)
        if tripped and not old[0]:
            self.say(f"actuator tripped ({reason} watchdog); it holds until re-armed by hold")
        elif old[0] and not tripped:
            self.say("actuator re-armed by a hold frame")
        if released and not old[2]:
            self.say("actuator released: the link fell silent in hold")
        if interlock != old[3]:
            self.say("interlock " + ("open: actuator holds, not ready" if interlock else "closed"))

    def run(self, stop: Callable[[], bool], duration: float | None = None) -> None:
        """Watch until ``stop()`` is true or ``duration`` [s] has passed."""
        t0 = time.monotonic()
        while not stop() and (duration is None or time.monotonic() - t0 < duration):
            self.watch()
            time.sleep(0.005)
        self.watch()

    def summary(self) -> str:
        """What was emulated: samples, frames, trips, faults applied."""
        s, log = self.rig.servo, self.rig.fault_log
        return (
            f"emulate: {self.rig.sample} samples ({self.rig.sample / self.rate:.1f} s), "
            f"{self.rig.frames_sent} frames sent, late blocks {self.rig.late_blocks}; actuator "
            f"trips {s.trips}" + (f" (last: {s.last_trip_reason})" if s.trips else "") + "; "
            f"faults: {log.frames_dropped} frames dropped, {log.error_frames} error frames, "
            f"{log.bus_off} bus-off"
        )

    def close(self) -> None:
        """Stop the clock and shut the bus down (idempotent)."""
        self.rig.close()
