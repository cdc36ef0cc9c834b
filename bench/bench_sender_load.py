"""The setpoint sender's deadline under load: its own process (shared memory) vs a thread.

    python bench/bench_sender_load.py [--runs 20] [--duration 3] [--rate 500]

Beside two busy processes per core and a disk writer that fsyncs, each run streams RUN-mode
setpoints at ``--rate`` for ``--duration`` s on a ``udp_multicast`` bus while the sending
process does what a live view does to a thread sender: a thread that holds the GIL in long
stretches (sorting a Python list, as a decoder, recorder or display does in pure Python). The
send times are those the sender stamped on each frame. Reported per sender, over all runs:
runs with a gap longer than the actuator's 50 ms heartbeat timeout (a trip), the largest gap
and the p99 of |period - T| (jitter). The baseline is a thread sender on the same setpoint
rules, fed from a bounded queue (what the in-process virtual rig used before every real-time
link got the sender process; ``ThreadSender``), measured in the same run.
"""

from __future__ import annotations

import argparse
import gc
import os
import queue
import random
import sys
import tempfile
import threading
import time
from dataclasses import replace

import can
import numpy as np
from _common import RIG, start_load

from rigdaq.bus.open import open_bus, receive_nothing
from rigdaq.bus.sender import open_sender
from rigdaq.bus.setpoint import (
    MIN_SLEEP,
    REALTIME_PRIORITY,
    Mode,
    Setpoint,
    SetpointCodec,
    next_setpoint,
    next_slot,
    realtime,
)
from rigdaq.config import load_rig

HEARTBEAT_TIMEOUT = 0.05


def _gil_holder(stop: threading.Event) -> None:
    data = [random.random() for _ in range(300_000)]
    while not stop.is_set():
        sorted(data)  # list.sort holds the GIL for its whole run (tens of ms)


class ThreadSender:
    """The baseline: a sender thread in this process on the same setpoint rules (the pure steps
    of :mod:`rigdaq.bus.setpoint`), fed from a bounded queue (80 ms of values), with what the
    thread sender did against the GIL (1 ms switch interval, ``gc.freeze``, ``SCHED_FIFO``)."""

    def __init__(self, cfg, buffer: float) -> None:
        self.queue: queue.Queue = queue.Queue(maxsize=max(2, round(buffer * cfg.setpoint.rate)))
        self.period = 1.0 / cfg.setpoint.rate
        self.codec = SetpointCodec(cfg.bus(cfg.setpoint.bus).dbc, cfg.setpoint.message)
        self.bus = open_bus(cfg.bus(cfg.setpoint.bus))
        receive_nothing(self.bus)
        self.skipped_periods = 0
        self.realtime_priority: int | None = None
        self._sent: list[can.Message] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._switch = sys.getswitchinterval()

    def start(self):
        sys.setswitchinterval(min(self._switch, 0.001))
        gc.freeze()
        self._thread.start()
        return self

    def _next(self) -> tuple[float, int] | None:
        try:
            return self.queue.get_nowait()
        except queue.Empty:
            return None

    def _run(self) -> None:
        self.realtime_priority = realtime(REALTIME_PRIORITY)
        last, t0, k = Setpoint(0.0, 0, 0, Mode.HOLD), time.perf_counter(), 0
        while not self._stop.is_set():
            new = self._next()
            last = next_setpoint(last, *(new or (None, None)))
            msg = self.codec.frame(*last, timestamp=time.time())
            self.bus.send(msg)
            with self._lock:
                self._sent.append(msg)
            k, skipped = next_slot(k, time.perf_counter() - t0, self.period)
            self.skipped_periods += skipped
            self._stop.wait(max(t0 + k * self.period - time.perf_counter(), MIN_SLEEP))

    def put(self, value: float, mode: int) -> bool:
        try:
            self.queue.put_nowait((value, mode))
        except queue.Full:
            return False
        return True

    def take_sent(self):
        with self._lock:
            out, self._sent = self._sent, []
        return out

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        self.bus.shutdown()
        sys.setswitchinterval(self._switch)
        gc.unfreeze()


def one_run(
    process: bool, rate: float, duration: float, channel: str
) -> tuple[np.ndarray, int, int | None]:
    """Send times [s] of one run, the periods skipped, the sender's real-time priority."""
    rig = load_rig(RIG)
    cfg = rig.can
    bus = replace(cfg.bus(cfg.setpoint.bus), interface="udp_multicast", channel=channel)
    cfg = replace(cfg, buses=(bus,), setpoint=replace(cfg.setpoint, rate=rate))
    sender = (open_sender(cfg, 0.08) if process else ThreadSender(cfg, 0.08)).start()
    stop = threading.Event()
    hog = threading.Thread(target=_gil_holder, args=(stop,), daemon=True)
    hog.start()
    times: list[float] = []
    t_end = time.monotonic() + duration
    k = 0
    try:
        while time.monotonic() < t_end:
            if sender.put(-0.001 * (k % 100), Mode.RUN):
                k += 1
            else:
                time.sleep(sender.period / 2)
            times += [m.timestamp for m in sender.take_sent()]
    finally:
        stop.set()
        hog.join()
        skipped, prio = sender.skipped_periods, sender.realtime_priority
        sender.stop()
    return np.asarray(times), skipped, prio


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--rate", type=float, default=500.0)
    a = ap.parse_args()
    fd, tmp = tempfile.mkstemp(prefix="rigdaq-bench-")
    os.close(fd)
    load = start_load(tmp)
    period = 1.0 / a.rate
    try:
        print(f"{len(load) - 1} busy processes + 1 fsync writer on {os.cpu_count()} cores")
        results: dict[str, list[np.ndarray]] = {"thread": [], "process": []}
        skipped = {"thread": 0, "process": 0}
        span = {"thread": 0.0, "process": 0.0}
        prio: dict[str, int | None] = {}
        for i in range(a.runs):
            for name in ("thread", "process"):
                t, sk, prio[name] = one_run(
                    name == "process", a.rate, a.duration, f"239.74.250.{i + 1}"
                )
                results[name].append(np.diff(t))
                skipped[name] += sk
                span[name] += t[-1] - t[0]
        for name, gaps in results.items():
            allg = np.concatenate(gaps)
            trips = sum(int((g > HEARTBEAT_TIMEOUT).any()) for g in gaps)
            jitter = np.abs(allg - period)
            print(
                f"{name:8} runs with a >50 ms gap (trip): {trips}/{a.runs}; largest gap "
                f"{allg.max() * 1e3:.1f} ms; jitter p99 {np.percentile(jitter, 99) * 1e3:.2f} ms,"
                f" p50 {np.percentile(jitter, 50) * 1e3:.2f} ms; frames {allg.size + len(gaps)}"
                f" in {span[name]:.1f} s,"
                f" periods skipped {skipped[name]}; SCHED_FIFO priority {prio[name]}"
            )
        g_t = np.concatenate(results["thread"]).max()
        g_p = np.concatenate(results["process"]).max()
        print(f"largest gap, thread / process: {g_t / g_p:.1f}x")
    finally:
        for p in load:
            p.kill()
        os.unlink(tmp)


if __name__ == "__main__":
    main()
