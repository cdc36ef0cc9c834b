"""The terminal view of ``rigdaq monitor``: running statistics, the live text drawn by a display
thread of its own, the setpoint stream's gaps and the summary printed at the end."""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    import can
    import numpy as np

    from rigdaq.bus.acquire import Acquisition
    from rigdaq.bus.pipeline import ConvertedBlock
    from rigdaq.config.rig import Rig
    from rigdaq.devices import Actuator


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


def frame_rates(acq: Acquisition, prev: dict[str, int], dt: float) -> tuple[str, float]:
    """Frames per second of each message since ``prev`` (updated), and the bits per second."""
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
