"""Setpoint period jitter at 500 Hz: rigdaq's setpoint sender vs python-can's send_periodic thread.

    python bench/bench_setpoint.py [--duration 10] [--rate 500]

Both send SETPOINT frames on a ``udp_multicast`` bus (the sender is a process of its own, which
python-can's in-process ``virtual`` bus cannot reach) for ``--duration`` seconds; the periods are
taken from the timestamps of a receiver on the same group. Reported per sender:
period p50/p99/max, |period - T| p50/p99, the shortest period (a catch-up burst shows as a
near-zero one) and, for rigdaq, the periods it skipped instead of bursting. The baseline is
python-can's ThreadBasedCyclicSendTask (what ``send_periodic`` uses off SocketCAN), measured in
the same run.
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

import numpy as np

from rigdaq.bus.open import open_bus
from rigdaq.bus.sender import SetpointProcess
from rigdaq.bus.setpoint import Mode
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.can import BusConfig

DBC = Path(__file__).resolve().parents[1] / "rigs" / "rigdaq.dbc"


def _bus(group: str) -> BusConfig:
    return BusConfig("rig", "udp_multicast", group, 1_000_000, False, DBC)


class Receiver:
    """A receiver on ``group`` in a thread of its own (the socket holds only ~280 datagrams);
    the kernel stamps each datagram on arrival, so a late read keeps the period."""

    def __init__(self, group: str) -> None:
        self.bus = open_bus(_bus(group))
        self.times: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            if (m := self.bus.recv(0.05)) is not None:
                self.times.append(m.timestamp)

    def periods(self) -> np.ndarray:
        """Stop receiving; the periods between the frames received [s]."""
        self._stop.set()
        self._thread.join()
        self.bus.shutdown()
        return np.diff(np.array(self.times))


def _report(name: str, dt: np.ndarray, period: float, extra: str = "") -> float:
    ms = dt * 1e3
    jit = np.abs(dt - period) * 1e3
    p50, p99 = np.percentile(ms, [50, 99])
    j50, j99 = np.percentile(jit, [50, 99])
    print(
        f"{name}: {dt.size + 1:,} frames, period p50 {p50:.3f} ms, p99 {p99:.3f} ms, "
        f"max {ms.max():.3f} ms, min {ms.min():.3f} ms; |jitter| p50 {j50:.3f} ms, "
        f"p99 {j99:.3f} ms{extra}"
    )
    return float(j99)


def rigdaq_sender(group: str, rate: float, duration: float) -> tuple[np.ndarray, int]:
    sender = SetpointProcess(_bus(group), rate=rate, capacity=int(rate)).start()
    rx = Receiver(group)
    try:
        end, i = time.monotonic() + duration, 0
        while time.monotonic() < end:
            while sender.put(1e-6 * (i % 1000), Mode.RUN):
                i += 1
            time.sleep(0.05)
            sender.take_sent()
    finally:
        skipped = sender.skipped_periods
        sender.stop()
    return rx.periods(), skipped


def python_can_periodic(group: str, rate: float, duration: float) -> np.ndarray:
    enc = BlockEncoder(DBC)
    msg = enc.encode_frames("SETPOINT", {"disp_cmd": [0.0]})[0]
    with open_bus(_bus(group)) as tx:
        rx = Receiver(group)
        task = tx.send_periodic(msg, 1.0 / rate)
        time.sleep(duration)
        task.stop()
        return rx.periods()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--rate", type=float, default=500.0)
    a = p.parse_args(argv)
    period = 1.0 / a.rate
    ours, skipped = rigdaq_sender("239.74.251.1", a.rate, a.duration)
    base = python_can_periodic("239.74.251.2", a.rate, a.duration)
    j_ours = _report("rigdaq sender process", ours, period, f"; skipped periods {skipped}")
    j_base = _report("python-can send_periodic (thread)", base, period)
    print(f"p99 |jitter| ratio python-can / rigdaq: {j_base / j_ours:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
