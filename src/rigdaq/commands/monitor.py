"""``rigdaq monitor RIG``: live view of a rig's channels, loads, frame rates and link health.

The acquisition runs as always (receive threads into bounded rings); this command polls it,
converts every sample and keeps running statistics, and hands a small snapshot to a display
thread at most ``--refresh`` times a second. A slow terminal only makes the display thread
miss snapshots (counted as dropped updates): it never holds up the poll, so it never costs a
sample. With ``--virtual`` the rig file's simulation truth runs on the hardware path
(:func:`rigdaq.sim.drivers.realtime_driver`): ``rigdaq emulate`` in a process of its own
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
from typing import TYPE_CHECKING, Any

from rigdaq.commands._live import add_foxglove_option, start_foxglove
from rigdaq.commands.monitor_view import (
    Display,
    SetpointStats,
    Stats,
    frame_rates,
    render,
    summary,
    trip_note,
)
from rigdaq.errors import BusError, ConfigError, RigdaqError

if TYPE_CHECKING:
    import numpy as np

    from rigdaq.bus.acquire import Acquisition
    from rigdaq.config.can import CanConfig
    from rigdaq.config.rig import Rig
    from rigdaq.devices import Twin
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
            from rigdaq.sim.drivers import realtime_driver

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
                rates, bits = frame_rates(acq, prev, now - last_draw)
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
