"""``rigdaq monitor RIG``: live view of a rig's channels, loads, frame rates and link health.

The acquisition runs as always (receive threads into bounded rings); this command polls it,
converts every sample and keeps running statistics, and hands a small snapshot to a display
thread at most ``--refresh`` times a second. A slow terminal only makes the display thread
miss snapshots (counted as dropped updates): it never holds up the poll, so it never costs a
sample. With ``--virtual`` the rig file's simulation truth runs on the hardware path
(:func:`rigdaq.sequence.virtual.realtime_driver`): ``rigdaq emulate`` in a process of its own
on a private ``udp_multicast`` link, the setpoint sender in another, holding the actuator in
hold; ``--drive sine`` streams a slow sine to the actuator through it (``--amplitude``,
``--period``; the sine starts and ends at rest, then the stream switches to hold). The summary
gives the setpoint stream's largest gap and jitter. The drive is checked against the rig's
stroke, velocity and acceleration limits before anything moves, and it is refused without
``--virtual``: on a real rig only ``rigdaq run`` moves the actuator (plan check, live limits,
ramp-down, recording).
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import math
import os
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TextIO

from rigdaq.commands._live import add_foxglove_option, start_foxglove
from rigdaq.errors import BusError, ConfigError, RigdaqError

if TYPE_CHECKING:
    import can
    import numpy as np

    from rigdaq.bus.acquire import Acquisition
    from rigdaq.bus.pipeline import ConvertedBlock
    from rigdaq.config.can import CanConfig
    from rigdaq.config.rig import Rig
    from rigdaq.devices import Actuator, Twin
    from rigdaq.sequence.drivers import RealtimeDriver

TARE_S = 0.5
FEED_S = 0.02
"""[s] of drive values per loop (the loop polls the acquisition as often)."""


def register(sub: Any) -> None:
    p = sub.add_parser("monitor", help="live view of channels, loads, frame rates, link health")
    p.add_argument("rig", help="rig file, e.g. rigs/multileaf-spring-only.yaml")
    p.add_argument("--virtual", action="store_true", help="run the rig's virtual twin")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    p.add_argument("--drive", choices=("none", "sine"), default="none", help="actuator drive")
    p.add_argument("--amplitude", type=float, default=16.0, metavar="MM", help="sine [mm]")
    p.add_argument("--period", type=float, default=10.0, metavar="S", help="sine period [s]")
    p.add_argument("--refresh", type=float, default=4.0, metavar="HZ", help="display rate")
    add_foxglove_option(p)
    p.set_defaults(func=run)


def sine(amplitude: float, period: float, rate: float, cycles: float) -> Iterator[float]:
    """x = -A (1 - cos(2 pi t / T)) [m]: from rest to -2A and back, ``cycles`` times."""
    n = round(cycles * period * rate)
    for k in range(n + 1):
        yield -amplitude * (1.0 - math.cos(2.0 * math.pi * k / (period * rate)))


def drive_cycles(args: argparse.Namespace) -> float:
    """Whole sine periods that fit the duration after the tare (at least one)."""
    return max(1.0, math.floor(((args.duration or 20.0) - 2 * TARE_S) / args.period))


def check_drive(rig: Rig, args: argparse.Namespace) -> None:
    """Refuse a drive on a real rig, or one that breaks the rig's limits, before motion."""
    if not args.virtual:
        raise ConfigError(
            rig.path,
            "--drive",
            args.drive,
            "--virtual (on a real rig only `rigdaq run` moves the actuator: plan check, "
            "live limits, ramp-down)",
        )
    import numpy as np

    from rigdaq.signals import check_limits

    rate = rig.can.setpoint.rate
    x = np.fromiter(sine(args.amplitude * 1e-3, args.period, rate, drive_cycles(args)), float)
    lim = rig.limits
    check_limits(
        np.arange(x.size) / rate,
        x,
        stroke=lim.stroke,
        max_velocity=lim.velocity,
        max_acceleration=lim.acceleration,
        name="monitor --drive sine",
    )


class SetpointStats:
    """Gaps between the SETPOINT frames sent (their send stamps): the largest, the count over
    the actuator's heartbeat timeout, and the jitter |gap - T| in 10 us bins for its p99."""

    BIN = 1e-5

    def __init__(self, rate: float, heartbeat_timeout: float = 0.05) -> None:
        self.period, self.timeout = 1.0 / rate, heartbeat_timeout
        self.frames = self.over = 0
        self.largest = 0.0
        self._last: float | None = None
        self._bins: dict[int, int] = {}

    def add(self, frames: list[can.Message]) -> None:
        import numpy as np

        if not frames:
            return
        t = np.array([m.timestamp for m in frames])
        if self._last is not None:
            t = np.concatenate([[self._last], t])
        self.frames += len(frames)
        self._last = float(t[-1])
        gaps = np.diff(t)
        if gaps.size == 0:
            return
        self.largest = max(self.largest, float(gaps.max()))
        self.over += int(np.count_nonzero(gaps > self.timeout))
        bins, counts = np.unique(
            (np.abs(gaps - self.period) / self.BIN).astype(int), return_counts=True
        )
        for b, c in zip(bins.tolist(), counts.tolist(), strict=True):
            self._bins[b] = self._bins.get(b, 0) + c

    def jitter(self, q: float) -> float:
        """The ``q`` quantile (0..1) of |gap - T| [s] (upper edge of its bin)."""
        total, seen = sum(self._bins.values()), 0
        for b in sorted(self._bins):
            seen += self._bins[b]
            if seen >= q * total:
                return (b + 1) * self.BIN
        return 0.0

    def line(self) -> str:
        return (
            f"setpoints: {self.frames} frames sent, largest gap {self.largest * 1e3:.1f} ms, "
            f"gaps over {self.timeout * 1e3:.0f} ms {self.over}, jitter p99 "
            f"{self.jitter(0.99) * 1e3:.2f} ms, p50 {self.jitter(0.5) * 1e3:.2f} ms"
        )


@dataclass
class Stats:
    """Running statistics of everything polled (the summary) and the latest values."""

    samples: int = 0
    started: float = field(default_factory=time.monotonic)
    latest: ConvertedBlock | None = None
    force_min: float = math.inf
    force_max: float = -math.inf
    disp_min: float = math.inf
    disp_max: float = -math.inf
    tripped: int = 0

    def add(self, c: ConvertedBlock, tripped: np.ndarray | None) -> None:
        import numpy as np

        if len(c) == 0:
            return
        self.samples += len(c)
        self.latest = c
        with np.errstate(all="ignore"):
            self.force_min = min(self.force_min, float(np.nanmin(c.actuator_force)))
            self.force_max = max(self.force_max, float(np.nanmax(c.actuator_force)))
            self.disp_min = min(self.disp_min, float(np.nanmin(c.displacement)))
            self.disp_max = max(self.disp_max, float(np.nanmax(c.displacement)))
        if tripped is not None:
            self.tripped += int(np.nansum(tripped))


class Display:
    """Draws snapshots in its own thread; a snapshot it had no time for is dropped, counted."""

    def __init__(self, out: TextIO, clear: bool) -> None:
        self.out, self.clear = out, clear
        self.shown = self.dropped = 0
        self._slot: str | None = None
        self._cv = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="rigdaq-monitor", daemon=True)
        self._thread.start()

    def offer(self, text: str) -> None:
        with self._cv:
            if self._slot is not None:
                self.dropped += 1
            self._slot = text
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._slot is None and not self._stop:
                    self._cv.wait()
                if self._slot is None:
                    return
                text, self._slot = self._slot, None
            self.out.write(("\x1b[H\x1b[2J" if self.clear else "") + text + "\n")
            self.out.flush()
            self.shown += 1

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=2.0)


def _loads_lines(c: ConvertedBlock) -> list[str]:
    lines = ["6clc     Fx [N]    Fy [N]    Fz [N]  Mx [N.m]  My [N.m]  Mz [N.m]"]
    for name, loads in c.loads.items():
        v = loads[-1]
        lines.append(f"{name:6}" + "".join(f"{x:10.1f}" for x in v))
    return lines


def _cells_line(c: ConvertedBlock) -> list[str]:
    f = c.force[-1]
    pairs = [f"{n}={v:8.1f}" for n, v in zip(c.cells, f, strict=True)]
    return ["cells [N]: " + "  ".join(pairs[:6]), "           " + "  ".join(pairs[6:])]


def _rates(acq: Acquisition, prev: dict[str, int], dt: float) -> tuple[str, float]:
    from rigdaq.bus.busload import frame_bits

    now = dict(acq.health.messages)
    rates = {m: (n - prev.get(m, 0)) / dt for m, n in now.items()}
    prev.clear()
    prev.update(now)
    bits = sum(rates.values()) * frame_bits(8)
    text = "  ".join(f"{m} {r:5.0f}/s" for m, r in sorted(rates.items()))
    return text, bits


def _health_line(acq: Acquisition) -> str:
    h = acq.health
    buses = list(h.buses.values())
    errors = sum(b.error_frames for b in buses)
    bus_off = sum(b.bus_off_events for b in buses)
    ring = sum(b.buffer_full for b in buses)
    return (
        f"link: missing {sum(h.missing_frames.values())}  samples lost {h.samples_lost}  "
        f"incomplete {h.samples_incomplete}  wrong dlc {sum(h.wrong_dlc.values())}  "
        f"unknown ids {sum(h.unknown_ids.values())}  error frames {errors}  bus-off {bus_off}  "
        f"ring full {ring}  flags {sum(h.flags.values())}"
    )


def render(rig: Rig, acq: Acquisition, stats: Stats, rates: str, load: float) -> str:
    """The live view's text."""
    elapsed = time.monotonic() - stats.started
    lines = [f"rigdaq monitor: {rig.name}  t = {elapsed:6.1f} s  samples {stats.samples}"]
    c = stats.latest
    if c is not None and len(c):
        lines.append(
            f"actuator: displacement {c.displacement[-1] * 1e3:8.2f} mm   "
            f"spring force {c.actuator_force[-1] / 1e3:8.3f} kN"
        )
        lines += _cells_line(c) + _loads_lines(c)
    lines.append(f"frames: {rates}")
    lines.append(f"bus load {load * 100:5.1f} %")
    lines.append(_health_line(acq))
    return "\n".join(lines)


_TRIP_CAUSE = {
    "heartbeat": "its heartbeat watchdog: no new SETPOINT heartbeat for {hb:.0f} ms, the "
    "setpoint sender was held off (a loaded machine starves it)",
    "counter": "its counter watchdog: the setpoint counter did not advance for {cnt:.0f} ms in "
    "run mode",
}


def trip_note(servo: Actuator) -> str | None:
    """Why the virtual servo tripped, in words (None if it never did)."""
    if not servo.trips:
        return None
    p = servo.params
    cause = _TRIP_CAUSE.get(servo.last_trip_reason or "", "{reason}").format(
        hb=p.heartbeat_timeout * 1e3,
        cnt=p.counter_timeout * 1e3,
        reason=servo.last_trip_reason,
    )
    return (
        f"virtual actuator tripped {servo.trips} time(s), last by {cause}; it holds its "
        "position until re-armed by a hold frame"
    )


def summary(
    rig: Rig,
    acq: Acquisition,
    stats: Stats,
    display: Display,
    trip: str | None = None,
    setpoints: str | None = None,
) -> str:
    """The text printed when the monitor ends (``trip``: why a virtual actuator tripped;
    ``setpoints``: the stream's gaps, :class:`SetpointStats`)."""
    h = acq.health
    elapsed = time.monotonic() - stats.started
    return "\n".join(
        [
            f"summary: {rig.name}, {elapsed:.1f} s, {stats.samples} samples "
            f"({stats.samples / max(elapsed, 1e-9):.0f}/s), frames lost {h.frames_lost}, "
            f"samples lost {h.samples_lost}",
            f"displacement {stats.disp_min * 1e3:.2f} .. {stats.disp_max * 1e3:.2f} mm, "
            f"spring force {stats.force_min / 1e3:.2f} .. {stats.force_max / 1e3:.2f} kN",
            f"actuator tripped in {stats.tripped} samples; display updates shown "
            f"{display.shown}, dropped {display.dropped} (a slow terminal drops only these)",
        ]
        + ([] if setpoints is None else [setpoints])
        + ([] if trip is None else [trip])
    )


class _Session:
    """Acquisition of one monitor run; with ``--virtual`` the rig's virtual twin and the
    real-time driver (the hardware path: sender process, heartbeat, counter), whose setpoint
    stream holds the actuator until ``--drive`` moves it."""

    def __init__(self, rig: Rig, args: argparse.Namespace) -> None:
        from rigdaq.bus.pipeline import converter_for

        self.rig, self.args = rig, args
        self.converter = converter_for(rig)
        self.driver: RealtimeDriver | None = None
        self.twin: Twin | None = None
        self.acq: Acquisition | None = None
        self.cfg: CanConfig = rig.can
        self.setpoints = SetpointStats(rig.can.setpoint.rate)
        self.feeder: Feeder | None = None

    def start(self) -> Acquisition:
        from rigdaq.bus.acquire import Acquisition

        if self.args.virtual:  # the simulator is chosen here, at the edge
            from rigdaq.sequence.virtual import realtime_driver

            driver = self.driver = realtime_driver(self.rig)
            self.twin, self.cfg, self.acq = driver.twin, driver.config, driver.acquisition
        else:  # the aligner waits the real-time horizon, a time (64 samples at 500 Hz)
            from rigdaq.bus.link import horizon

            self.acq = Acquisition(self.cfg, horizon=horizon(self.cfg)).start()
        if self.acq is None:
            raise BusError("the acquisition did not start")
        return self.acq

    def drive(self) -> None:
        a = self.args
        if self.driver is not None:
            rate = self.cfg.setpoint.rate
            values = sine(a.amplitude * 1e-3, a.period, rate, drive_cycles(a))
            self.feeder = Feeder(self.driver, values).start()

    def feed(self) -> None:
        """A steady wait; the setpoints sent meanwhile go to the statistics."""
        time.sleep(FEED_S)
        if self.driver is not None:
            self.setpoints.add(self.driver.sent())
        if self.feeder is not None and self.feeder.error is not None:
            raise self.feeder.error

    def stop(self) -> None:
        if self.feeder is not None:
            self.feeder.stop()
        if self.driver is not None:
            self.setpoints.add(self.driver.sent())
            self.driver.close()  # the stream ends in hold
        elif self.acq is not None:
            self.acq.stop()


class Feeder:
    """The drive's values into the real-time driver from a thread of their own, with
    ``SCHED_FIFO`` where permitted, then its last value in hold.

    The driver's counter advances only with the values fed, and at most 80 ms of them wait:
    polling, converting and drawing in the live view's main thread, starved of CPU by a loaded
    machine, would otherwise hold the counter and trip the actuator. Putting a value into the
    sender's shared ring takes microseconds, so the thread needs the GIL only briefly.
    """

    def __init__(self, driver: RealtimeDriver, values: Iterator[float]) -> None:
        self.driver, self.values = driver, values
        self.error: BusError | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rigdaq-drive", daemon=True)

    def start(self) -> Feeder:
        self._thread.start()
        return self

    def _run(self) -> None:
        import numpy as np

        from rigdaq.bus.setpoint import MODE_HOLD, MODE_RUN, REALTIME_PRIORITY, realtime

        realtime(REALTIME_PRIORITY - 1)
        n = max(1, round(FEED_S * self.driver.rate))
        last = 0.0
        try:
            while not self._stop.is_set():
                block = list(itertools.islice(self.values, n))
                if not block:
                    break
                self.driver.advance(np.asarray(block), MODE_RUN)
                last = block[-1]
            self.driver.advance(np.full(1, last), MODE_HOLD)
        except BusError as exc:
            self.error = exc

    def stop(self) -> None:
        """Stop feeding (the stream switches to hold at the last value)."""
        self._stop.set()
        self._thread.join(5.0)


def _try_tare(session: _Session, parts: list[dict[str, np.ndarray]], started: float) -> bool:
    """Tare on the samples at rest once ``TARE_S`` has passed, then start the drive."""
    import numpy as np

    n = sum(len(p[session.rig.cells[0]]) for p in parts)
    if time.monotonic() - started < TARE_S or n == 0:
        return False
    session.converter.tare({k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
    if session.args.drive == "sine":
        session.drive()
    return True


@contextlib.contextmanager
def _realtime_view(drive: bool) -> Iterator[None]:
    """``SCHED_FIFO`` for the whole live view (where permitted) while it drives, then the
    calling thread's policy as it was: the view's threads (poll, display, acquisition, all
    started inside and inheriting it) share the GIL with the drive's feeder, and a holder the
    OS preempts for a busy process holds the feeder off past the counter timeout. The view
    sleeps between polls, so it never spins."""
    if not drive:
        yield
        return
    from rigdaq.bus.setpoint import REALTIME_PRIORITY, realtime

    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    realtime(REALTIME_PRIORITY - 2)
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, param)


def run(args: argparse.Namespace) -> int:
    from rigdaq.config.rig import load_rig

    rig = load_rig(args.rig)
    if args.drive != "none":
        check_drive(rig, args)
    with _realtime_view(args.drive != "none"):
        return _view(rig, args)


def _view(rig: Rig, args: argparse.Namespace) -> int:
    session = _Session(rig, args)
    out = sys.stdout
    display = Display(out, clear=out.isatty())
    stats = Stats()
    tared = False
    prev: dict[str, int] = {}
    last_draw = time.monotonic()
    tare_parts: list[dict[str, np.ndarray]] = []
    fox = None
    try:
        acq = session.start()
        fox = start_foxglove(rig, args)  # once the rig is up: a client sees data at once
        stats.started = time.monotonic()  # the view's time runs from the first poll
        while args.duration is None or time.monotonic() - stats.started < args.duration:
            session.feed()
            s = acq.poll().samples
            if not tared:
                tare_parts.append(dict(s.values))
                tared = _try_tare(session, tare_parts, stats.started)
                continue
            conv = session.converter.convert(s)
            stats.add(conv, s.values.get("ACTUATOR_FB.tripped"))
            if fox is not None and len(conv):
                fox.publish(conv, (s.arrival * 1e9).astype("int64"))
            now = time.monotonic()
            if now - last_draw >= 1.0 / args.refresh:
                rates, bits = _rates(acq, prev, now - last_draw)
                bitrate = session.cfg.bus(session.cfg.setpoint.bus).bitrate
                last_draw = now
                display.offer(render(rig, acq, stats, rates, bits / bitrate))
                if fox is not None:
                    fox.link(acq.health.snapshot())
    finally:
        session.stop()
        display.close()
        if fox is not None:
            fox.close()
    trip = trip_note(session.twin.servo) if session.twin is not None else None
    sent = session.setpoints.line() if session.driver is not None else None
    print(summary(rig, acq, stats, display, trip, sent))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m rigdaq.commands.monitor ...``: this command on its own (used by scripts/demo)."""
    parser = argparse.ArgumentParser(prog="rigdaq")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["monitor", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args))
    except RigdaqError as exc:
        print(f"rigdaq monitor: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
