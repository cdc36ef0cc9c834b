"""Live views under load: ``rigdaq monitor --virtual --drive sine`` beside CPU hogs and an fsync.

    python bench/bench_live_load.py [--runs 20] [--duration 3] [--quiet-runs 5]

Each run is the real command in its own process (``python -m rigdaq.cli monitor RIG --virtual
--drive sine ...``: the virtual rig as ``rigdaq emulate`` in a process of its own, the
setpoint sender in another, the live view in rigdaq's), beside two busy processes per core and
a disk writer that fsyncs. From each run's summary: whether the virtual actuator tripped (its
own watchdogs, real timeouts: heartbeat 50 ms, counter 100 ms), the setpoint stream's largest
gap and its jitter p99 (the sender's send stamps), samples lost. The baseline is the same
command on the same machine without the load (``--quiet-runs``), measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass

from _common import RIG, start_load

SETPOINTS = re.compile(
    r"setpoints: (\d+) frames sent, largest gap ([\d.]+) ms, gaps over 50 ms (\d+), "
    r"jitter p99 ([\d.]+) ms"
)
TRIPPED = re.compile(r"virtual actuator tripped (\d+) time\(s\), last by its (\w+) watchdog")
LOST = re.compile(r"samples lost (\d+)\n")


@dataclass
class Run:
    frames: int
    largest_ms: float
    over_50: int
    p99_ms: float
    trips: int
    trip_by: str | None
    samples_lost: int


def monitor(duration: float) -> Run:
    """One live view, its summary parsed."""
    argv = [
        sys.executable, "-m", "rigdaq.cli", "monitor", str(RIG), "--virtual", "--drive", "sine",
        "--duration", f"{duration:g}", "--period", "2", "--amplitude", "5", "--refresh", "2",
    ]  # fmt: skip
    out = subprocess.run(argv, capture_output=True, text=True, timeout=300, check=True).stdout
    sp = SETPOINTS.search(out)
    if sp is None:
        raise RuntimeError(f"no setpoint line in the summary:\n{out[-2000:]}")
    trip = TRIPPED.search(out)
    lost = LOST.search(out[out.index("summary:") :])
    return Run(
        frames=int(sp.group(1)),
        largest_ms=float(sp.group(2)),
        over_50=int(sp.group(3)),
        p99_ms=float(sp.group(4)),
        trips=int(trip.group(1)) if trip else 0,
        trip_by=trip.group(2) if trip else None,
        samples_lost=int(lost.group(1)) if lost else -1,
    )


def report(name: str, runs: list[Run]) -> float:
    tripped = [r for r in runs if r.trips]
    by = sorted({r.trip_by for r in tripped if r.trip_by})
    p99 = sorted(r.p99_ms for r in runs)
    largest = max(r.largest_ms for r in runs)
    print(
        f"{name:8} runs with a trip: {len(tripped)}/{len(runs)}"
        + (f" (by {', '.join(by)})" if by else "")
        + f"; runs with a setpoint gap > 50 ms: {sum(1 for r in runs if r.over_50)}"
        f"; largest gap {largest:.1f} ms; jitter p99 median {p99[len(p99) // 2]:.2f} ms, "
        f"worst {p99[-1]:.2f} ms; frames {sum(r.frames for r in runs)}; samples lost "
        f"{sum(r.samples_lost for r in runs)}"
    )
    return largest


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--quiet-runs", type=int, default=5)
    ap.add_argument("--duration", type=float, default=3.0)
    a = ap.parse_args()
    quiet = [monitor(a.duration) for _ in range(a.quiet_runs)]
    fd, tmp = tempfile.mkstemp(prefix="rigdaq-bench-")
    os.close(fd)
    load = start_load(tmp)
    try:
        loaded = [monitor(a.duration) for _ in range(a.runs)]
    finally:
        for p in load:
            p.kill()
        os.unlink(tmp)
    cores = os.cpu_count()
    print(f"rigdaq monitor --virtual --drive sine, {a.duration:g} s each, on {cores} cores")
    g_quiet = report("quiet", quiet)
    print(f"then beside {len(load) - 1} busy processes and 1 fsync writer:")
    g_load = report("loaded", loaded)
    print(f"largest gap, loaded / quiet: {g_load / g_quiet:.1f}x")


if __name__ == "__main__":
    main()
