"""Child script for the kill -9 test: a live recording of synthetic frames until killed.

Usage: python kill_child.py ROOT RATE. Prints "run <dir>" once, then after each block
"put <wall time ns> <rx frames queued so far> <rx frames fsynced so far>" (flushed), so the
parent knows what was handed to the recorder, and what it had made durable, before SIGKILL.
"""

import sys
import time
from pathlib import Path

from rigdaq.bus.samples import SampleDecoder
from rigdaq.config import load_rig
from rigdaq.record.live import LiveRecording
from rigdaq.record.synthetic import SyntheticFrames

RIG = Path(__file__).resolve().parents[2] / "rigs" / "multileaf-spring-only.yaml"


def main(root: str, rate: float) -> None:
    rig = load_rig(RIG)
    dec = SampleDecoder(rig.can)
    live = LiveRecording(rig, dec.columns, root, recorder_options={"flush_interval": 0.25})
    print(f"run {live.run.path}", flush=True)
    gen = SyntheticFrames(rig.can, start_ns=time.time_ns())
    per_block = 20
    period = per_block * 7 / rate
    live.step_start(0, "signal", "signal")
    sent = 0
    t_next = time.monotonic()
    while True:
        rx, tx = gen.block(per_block)
        live.add({"rig": rx}, dec.process({"rig": rx}))
        live.sent("rig", tx)
        sent += len(rx)
        synced = live.stats().frames_synced.get("/can/rig/rx", 0)
        print(f"put {time.time_ns()} {sent} {synced}", flush=True)
        t_next += period
        time.sleep(max(0.0, t_next - time.monotonic()))


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]))
