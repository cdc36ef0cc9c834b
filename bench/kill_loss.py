"""Benchmark: what a kill -9 of a real-time run loses (docs/recording.md promises under 1 s).

Run ``python bench/kill_loss.py [--kills 10] [--seed 19] [--busy N]``. Each kill starts
``rigdaq run --virtual --realtime`` (a tare, then signal 3-short), waits for its first progress
line (recording has started) and a random delay (0.3-6 s, seeded), SIGKILLs it, runs
``rigdaq recover`` and takes the loss as the kill's wall-clock time minus the last received frame
recovered (tests/record/realtime_kill.py, shared with the test). A run that stopped on its own
before its kill (its actuator tripped on a machine too busy for the real-time rig) is counted
and run again. ``--busy N`` adds N busy-looping processes and a disk writer that fsyncs 1 MiB
at a time (bench/_common.py) beside the runs. Printed: each loss, recover's own ``unflushed_s``
(file last written - last frame), the largest loss and the ratio max loss / 1 s (the bound; under
1 holds it), and the load average before and after.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import random
import sys
import tempfile
from pathlib import Path

from _common import _busy, _fsync_writer

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "record"))
from realtime_kill import Kill, RunEnded, kill_once

BOUND_S = 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--seed", type=int, default=19)
    ap.add_argument("--busy", type=int, default=0, help="busy processes beside (and a disk writer)")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory(prefix="kill-loss-") as tmp:
        load: list[mp.Process] = []
        if args.busy:
            load = [mp.Process(target=_busy, daemon=True) for _ in range(args.busy)]
            load.append(mp.Process(target=_fsync_writer, args=(f"{tmp}/load",), daemon=True))
            for p in load:
                p.start()
        kills: list[Kill] = []
        ended = 0
        try:
            while len(kills) < args.kills and ended < 3 * args.kills:
                delay = rng.uniform(0.3, 6.0)
                try:
                    k = kill_once(Path(tmp) / str(len(kills) + ended), delay)
                except RunEnded:
                    ended += 1
                    print(f"  run stopped on its own before its kill ({delay:.2f} s): again")
                    continue
                kills.append(k)
                print(
                    f"kill {len(kills):2d}: after {k.delay_s:5.2f} s lost {k.lost_s:.3f} s "
                    f"({k.frames} rx frames kept, recover's unflushed_s "
                    f"{k.report['unflushed_s']:.3f} s, exit {k.recover})",
                    flush=True,
                )
        finally:
            for p in load:
                p.kill()
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if not kills:
        print("no kill measured")
        return
    worst = max(k.lost_s for k in kills)
    print(
        f"{len(kills)} kills ({ended} runs stopped on their own first): lost "
        f"{', '.join(f'{k.lost_s:.3f}' for k in kills)} s; max {worst:.3f} s; "
        f"ratio max loss / {BOUND_S:g} s bound = {worst / BOUND_S:.2f}"
    )


if __name__ == "__main__":
    main()
