"""Setpoint period jitter at 500 Hz: rigdaq's SetpointStream vs python-can's send_periodic thread.

    python bench/bench_setpoint.py [--duration 10] [--rate 500]

Both send SETPOINT frames on a virtual bus for ``--duration`` seconds; the periods are taken from
the receiver-side timestamps (the virtual bus stamps each frame at send). Reported per sender:
period p50/p99/max, |period - T| p50/p99, the shortest period (a catch-up burst shows as a
near-zero one) and, for rigdaq, the periods it skipped instead of bursting. The baseline is
python-can's ThreadBasedCyclicSendTask (what ``send_periodic`` uses off SocketCAN), measured in
the same run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import can
import numpy as np

from rigdaq.bus.setpoint import SetpointStream
from rigdaq.canmodel.encoder import BlockEncoder

DBC = Path(__file__).resolve().parents[1] / "rigs" / "rigdaq.dbc"


def _periods(rx: can.BusABC) -> np.ndarray:
    ts = []
    while (m := rx.recv(0)) is not None:
        ts.append(m.timestamp)
    return np.diff(np.array(ts))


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


def rigdaq_stream(channel: str, rate: float, duration: float) -> tuple[np.ndarray, int]:
    enc = BlockEncoder(DBC)
    with (
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as tx,
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as rx,
    ):
        n = int(duration * rate)
        s = SetpointStream(tx, enc, (1e-6 * (i % 1000) for i in range(n)), rate=rate)
        with s:
            time.sleep(duration)
        return _periods(rx), s.skipped_periods


def python_can_periodic(channel: str, rate: float, duration: float) -> np.ndarray:
    enc = BlockEncoder(DBC)
    msg = enc.encode_frames("SETPOINT", {"disp_cmd": [0.0]})[0]
    with (
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as tx,
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as rx,
    ):
        task = tx.send_periodic(msg, 1.0 / rate)
        time.sleep(duration)
        task.stop()
        return _periods(rx)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--rate", type=float, default=500.0)
    a = p.parse_args(argv)
    period = 1.0 / a.rate
    ours, skipped = rigdaq_stream("bench-sp-1", a.rate, a.duration)
    base = python_can_periodic("bench-sp-2", a.rate, a.duration)
    j_ours = _report("rigdaq SetpointStream", ours, period, f"; skipped periods {skipped}")
    j_base = _report("python-can send_periodic (thread)", base, period)
    print(f"p99 |jitter| ratio python-can / rigdaq: {j_base / j_ours:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
