"""The virtual rig as a stand-alone process on any python-can bus (``rigdaq emulate``).

The rig file's simulation truth runs on its own real-time sample clock
(:class:`rigdaq.sim.rig.VirtualRig`) and speaks exactly the frames hardware would: SETPOINT in,
ACTUATOR_FB and the amplifiers' frames out, with the actuator's heartbeat and counter
watchdogs. The amplifiers are whatever the rig's channel map describes (the twins of
:mod:`rigdaq.sim.twins`): the default BRIDGE frames, frames of any DBC with a counter of any
name, frames released by a SYNC (the emulator's own ahead of each sample, or rigdaq's
``produce_sync`` SYNC, answered as it comes), or counter-less frames sent one sample at a time
on the emulator's own clock, which ``clock_drift`` [ppm] makes run slow or fast. It is a lab
tool (rehearse a sequence, train an operator, check a rig file) and the far end of the
hardware-path tests.

Faults are given as ``KIND[:key=value,...]`` (times in seconds; ``at`` from the start of the
emulation, or from the signal for faults fired by SIGUSR1; ``for=0`` means for ever):

=================  ==========================================================================
``drops``          each device frame vanishes with ``probability`` (default 0.2)
``stall``          no frame at all (the device network falls silent)
``bus-off``        the controller's bus-off error frame, then ``for`` seconds of silence
``errors``         a burst of ``count`` protocol error frames (default 5)
``interlock``      the actuator's interlock opens (it holds; not ready) for ``for`` seconds
``amplifier-stop`` one amplifier (``amplifier=front|rear``: the messages of its cells) stops
``duplicate``      the frame of ``message`` (default: the first cell's) is sent twice, in
                   ``count`` samples from ``at`` (default 1)
``late``           the frame of ``message`` is held back ``by`` seconds (at least one sample;
                   default 2 s, beyond the acquisition's horizon at 50 Hz), in ``count``
                   samples from ``at``
=================  ==========================================================================

What the actuator does (trips and why, release, re-arm, interlock) is printed as one line each,
so an operator, or a test in another process, sees it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO

from rigdaq.errors import ConfigError
from rigdaq.sim.amplifier import FRONT_MESSAGES, REAR_MESSAGES
from rigdaq.sim.faults import (
    BusOff,
    DelayFrames,
    DropFrames,
    DuplicateFrames,
    ErrorBurst,
    Fault,
    RandomDrops,
    Stall,
)
from rigdaq.sim.rig import VirtualRig
from rigdaq.sim.twins import amplifier_twin

if TYPE_CHECKING:
    from rigdaq.config.rig import Rig
    from rigdaq.sim.twins import AmplifierTwin

FAULT_KINDS = (
    "drops",
    "stall",
    "bus-off",
    "errors",
    "interlock",
    "amplifier-stop",
    "duplicate",
    "late",
)
_KEYS = {"at", "for", "probability", "count", "amplifier", "message", "by"}
_NUMBERS = ("probability", "count", "by")
_FOREVER = 1 << 40  # samples: "for=0"
_BRIDGES = {"front": FRONT_MESSAGES, "rear": REAR_MESSAGES}
MAX_DRIFT = 1e4
"""[ppm] the largest clock drift emulated (1 %; crystals are within 100)."""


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

    def build(
        self,
        first_sample: int,
        rate: float,
        amplifiers: Mapping[str, tuple[str, ...]] = _BRIDGES,
    ) -> list[Fault | Interlock]:
        """The faults of this spec for a rig at ``rate`` [Hz], ``at`` counted from
        ``first_sample``; ``amplifiers`` the DBC messages of each 6clc's amplifier
        (``front``, ``rear``: :func:`amplifier_messages`; the BRIDGE frames by default)."""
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
        if self.kind in ("duplicate", "late"):
            message = o.get("message", amplifiers["front"][0])
            count = int(self._float("count", 1))
            if count < 1:
                raise ConfigError("--fault", f"{self.text}: count", count, "count >= 1")
            if self.kind == "duplicate":
                return [DuplicateFrames(message, start, count)]
            by = max(1, round(self._float("by", 2.0) * rate))
            return [DelayFrames(message, start, count, by)]
        amp = o.get("amplifier", "front")
        if amp not in amplifiers:
            raise ConfigError("--fault", f"{self.text}: amplifier", amp, "front or rear")
        return [DropFrames(m, start, n) for m in amplifiers[amp]]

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
        for key in _NUMBERS:
            if key in opts:
                float(opts[key])
    except ValueError:
        raise ConfigError(
            "--fault", text, rest, "numbers for at, for, probability, count, by"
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
    clock_drift : float
        [ppm] the emulated devices' sample clock against the rig file's sample rate (positive:
        slow), as an amplifier's crystal drifts; the ``time`` framing estimates it.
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
        clock_drift: float = 0.0,
    ) -> None:
        from rigdaq.bus.open import open_bus
        from rigdaq.config.can import on_channel
        from rigdaq.config.truth import load_truth

        if rig.simulation is None:
            raise ConfigError(rig.path, "simulation", None, "a simulation file to emulate")
        if not abs(clock_drift) <= MAX_DRIFT:
            raise ConfigError("--clock-drift", "", clock_drift, f"at most {MAX_DRIFT:g} ppm")
        self.config = on_channel(rig.can, interface, channel)
        bus_cfg = self.config.bus(self.config.setpoint.bus)
        self.bus_cfg = bus_cfg
        self.rate = self.config.sample_rate
        self.on_signal = tuple(on_signal)
        self._out = out
        self._interlocks: list[Interlock] = []
        self._lock = threading.Lock()
        self.amplifiers = amplifier_messages(rig)
        twin = amplifier_twin(rig, self.config)  # CANopen nodes served on the emulated bus
        truth = load_truth(rig.simulation)
        self.rig = VirtualRig(
            truth,
            open_bus(bus_cfg),
            dbc=bus_cfg.dbc,
            sample_rate=self.rate,
            own_bus=True,
            amplifiers=twin,
            clock_drift=clock_drift,
        )
        self.framing = _framing(twin, clock_drift)
        try:
            for spec in self.on_signal:
                self._faults(spec, 0)  # a bad one is refused now, not when the signal comes
            for fault in self._add(faults, 0):
                self.rig.inject(fault)
        except ConfigError:
            self.rig.close()
            raise
        self._state: tuple[object, ...] = ()
        self.events: list[str] = []

    def _faults(self, spec: FaultSpec, first: int) -> list[Fault | Interlock]:
        out = spec.build(first, self.rate, self.amplifiers)
        names = sorted(set(self.rig.faults.names.values()))
        for f in out:
            if isinstance(f, DuplicateFrames | DelayFrames) and f.message not in names:
                expected = "a message of the DBC: " + ", ".join(names)
                raise ConfigError("--fault", f"{spec.text}: message", f.message, expected)
        return out

    def _add(self, specs: Iterable[FaultSpec], first: int) -> list[Fault]:
        """The rig's faults of ``specs`` from sample ``first``; their interlocks scheduled here."""
        out: list[Fault] = []
        for spec in specs:
            for f in self._faults(spec, first):
                if isinstance(f, Interlock):
                    with self._lock:
                        self._interlocks.append(f)
                else:
                    out.append(f)
        return out

    def fire(self) -> None:
        """Inject the ``on_signal`` faults now (``at`` counted from the next sample)."""
        self.say(f"signal: injecting {', '.join(s.text for s in self.on_signal) or 'nothing'}")
        self.rig.inject_from_now(lambda now: self._add(self.on_signal, now))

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
            f"faults: {log.frames_dropped} frames dropped, "
            f"{sum(log.duplicated.values())} duplicated, {sum(log.delayed.values())} delayed, "
            f"{log.error_frames} error frames, {log.bus_off} bus-off"
        )

    def close(self) -> None:
        """Stop the clock and shut the bus down (idempotent)."""
        self.rig.close()


def amplifier_messages(rig: Rig) -> dict[str, tuple[str, ...]]:
    """The DBC messages carrying each 6clc's cells (``front``, ``rear``), in the rig's order."""
    out: dict[str, list[str]] = {"front": [], "rear": []}
    for i, cell in enumerate(rig.cells):
        ch = rig.can.channel(cell)
        name = rig.can.bus(ch.bus).codec().resolve(ch.message, ch.signal).name
        side = out["front" if i < 6 else "rear"]
        if name not in side:
            side.append(name)
    return {k: tuple(v) for k, v in out.items()}


def _framing(twin: AmplifierTwin | None, clock_drift: float) -> str:
    """How the emulated amplifiers frame their samples, for the start line."""
    if twin is None:
        return "BRIDGE frames with counters"
    if twin.released_by:
        ids = ", ".join(f"0x{i:03X}" for i, _ in sorted(twin.released_by))
        return f"frames released by rigdaq's SYNC {ids}"
    if twin.paced:
        return f"counter-less frames on the emulator's clock ({clock_drift:+g} ppm)"
    return "frames with their SYNC" if twin.lead else "frames with counters"
