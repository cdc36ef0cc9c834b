"""Live pipeline on the virtual bus at 8,000 frames/s: loss, CPU share, arrival-to-sample latency.

    python bench/bench_pipeline.py [--duration 20] [--fps 8000] [--poll 0.005]
    python bench/bench_pipeline.py --duration 600      # the 10-minute run

A sender thread plays the amplifiers and the actuator (7 frames per sample of the default rig,
rigs/rigdaq.dbc) at ``--fps`` frames/s on an absolute 1 ms schedule; rigdaq's Acquisition
receives them in its own thread, and this script's main thread polls, decodes, aligns and
converts them to cell forces and 6clc loads every ``--poll`` seconds. Reported: frames lost
(any cause), the CPU share of one core used by the receive thread and the consumer together
(per-thread CPU clocks; the sender's share separately), and the latency from a frame's
timestamp (set at send by the virtual bus) to its converted sample, p50/p99/max.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import can
import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent / "tests"))

from bench_decode import converter  # noqa: E402

from bus.conftest import rig_config, sample_frames  # noqa: E402
from rigdaq.bus.acquire import Acquisition  # noqa: E402
from rigdaq.canmodel.encoder import BlockEncoder  # noqa: E402


def _cpu(thread: threading.Thread) -> float:
    if thread.ident is None:
        return 0.0
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


class Sender(threading.Thread):
    """The virtual rig's device frames at a fixed frame rate (absolute 1 ms schedule)."""

    def __init__(self, channel: str, fps: float, duration: float) -> None:
        super().__init__(name="bench-sender", daemon=True)
        enc = BlockEncoder(ROOT.parent / "rigs" / "rigdaq.dbc")
        frames = sample_frames(enc, np.arange(4096))
        ids = [enc.decoder.message(m).frame_id for m in frames]
        self.samples = [
            [(i, frames[m][0][k].tobytes()) for i, m in zip(ids, frames, strict=True)]
            for k in range(4096)
        ]
        self.rate = fps / len(ids)
        self.duration = duration
        self.sent = 0
        self.cpu = 0.0
        self.bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)

    def run(self) -> None:
        t0 = time.perf_counter()
        k = 0
        total = int(self.duration * self.rate)
        while k < total:
            due = min(total, int((time.perf_counter() - t0) * self.rate) + 1)
            for j in range(k, due):
                for fid, data in self.samples[j % 4096]:
                    self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
                    self.sent += 1
            k = due
            time.sleep(max(0.0, t0 + (k / self.rate) - time.perf_counter()))
        self.cpu = time.thread_time()
        self.bus.shutdown()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=20.0, help="seconds (600 for 10 minutes)")
    p.add_argument("--fps", type=float, default=8000.0, help="frames per second")
    p.add_argument("--poll", type=float, default=0.005, help="consumer poll period [s]")
    a = p.parse_args(argv)
    cfg = rig_config("bench-pipeline", sample_rate=a.fps / 7)
    conv = converter()
    sender = Sender("bench-pipeline", a.fps, a.duration)
    lat: list[np.ndarray] = []
    n_samples = 0
    me = threading.current_thread()
    with Acquisition(cfg) as acq:
        rx = acq.threads["rig"]
        c_rx0, c_me0, t0 = _cpu(rx), _cpu(me), time.perf_counter()
        sender.start()
        while sender.is_alive() or acq.rings["rig"]:
            time.sleep(a.poll)
            s = acq.poll().samples
            out = conv.convert(s)
            lat.append(time.time() - s.arrival)
            n_samples += len(out)
        wall = time.perf_counter() - t0
        c_rx, c_me = _cpu(rx) - c_rx0, _cpu(me) - c_me0
        n_samples += len(conv.convert(acq.poll(flush=True).samples))
    sender.join()
    c_tx = sender.cpu
    h = acq.health.snapshot()
    latency = np.concatenate(lat) * 1e3
    expect = int(a.duration * sender.rate)
    lost = h["frames_lost"] + h["samples_incomplete"] + (expect - n_samples)
    print(
        f"duration {wall:.1f} s, {sender.sent:,} frames sent ({sender.sent / wall:,.0f} frames/s)"
    )
    got = h["buses"]["rig"]["frames"]
    print(f"frames received {got:,}, samples converted {n_samples:,} of {expect:,}")
    print(
        f"loss: frames_lost {h['frames_lost']}, samples incomplete {h['samples_incomplete']}, "
        f"lost {h['samples_lost']}, ring high water {acq.rings['rig'].high_water} frames"
    )
    print(
        f"CPU share of one core: receive thread {c_rx / wall:.1%} + consumer {c_me / wall:.1%} "
        f"= {(c_rx + c_me) / wall:.1%} (sender, i.e. the simulated rig: {c_tx / wall:.1%})"
    )
    p50, p99 = np.percentile(latency, [50, 99])
    print(
        f"frame arrival -> converted sample latency: p50 {p50:.2f} ms, p99 {p99:.2f} ms, "
        f"max {latency.max():.2f} ms (poll period {a.poll * 1e3:.0f} ms)"
    )
    print("result:", "no loss" if lost == 0 else f"LOSS ({lost})")
    return 0 if lost == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
