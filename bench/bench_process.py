"""Benchmark: ``rigdaq process`` (MCAP -> HDF5, streaming) against real time, with peak RSS.

Run ``python bench/bench_process.py [--minutes M]``. The issue asks for one hour at 8,000
frames/s (28.8 M frames) within a minute. Generating an hour of frames takes a while, so by
default M = 5 minutes of bus time (2.4 M frames) are recorded and the hour is extrapolated
linearly (processing is a stream of fixed-size blocks: time grows linearly, memory does not);
``--minutes 60`` measures the hour itself. Processing runs in a child process so that its peak
RSS is its own. Baseline in the same run: reading the same MCAP with the python ``mcap``
package's NonSeekingReader (no decoding at all), scaled to the same frames.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import BUS_RATE, fast_rig
from mcap.reader import NonSeekingReader

from rigdaq.record.mcap_writer import FrameRecorder
from rigdaq.record.metadata import run_metadata
from rigdaq.record.run import finish_file, new_run
from rigdaq.record.synthetic import SyntheticFrames


def record(root: Path, minutes: float) -> tuple[Path, int]:
    """A run of ``minutes`` of a saturated bus (no live HDF5: ``process`` writes it)."""
    rig, text = fast_rig()
    rd = new_run(root)
    gen = SyntheticFrames(rig.can)
    n = int(minutes * 60 * rig.can.sample_rate)
    meta = run_metadata(rig, run_id=rd.id)
    meta["rig"]["yaml"] = text
    frames = 0
    with FrameRecorder(rd.mcap_partial, metadata=meta, fsync=False) as rec:
        for rx, tx in gen.blocks(n, 2000):
            while not rec.put_frames("rig", rx):
                time.sleep(0.01)
            rec.put_sent("rig", tx)
            frames += len(rx) + len(tx)
    finish_file(rd.mcap_partial)
    return rd.path, frames


def _child(run: str) -> None:
    from rigdaq.record.process import process_run

    t0 = time.perf_counter()
    res = process_run(run)
    print(f"{time.perf_counter() - t0} {res.rows} {res.frames}")


def _baseline(mcap: Path, limit: int) -> tuple[float, int]:
    t0 = time.perf_counter()
    n = 0
    with open(mcap, "rb") as f:
        for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
            n += 1
            if n >= limit:
                break
    return time.perf_counter() - t0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="bus time to record [min]")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child)
        return
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run, frames = record(Path(tmp), args.minutes)
        gen_s = time.perf_counter() - t0
        mcap = run / "run.mcap"
        out = subprocess.run(
            [sys.executable, __file__, "--child", str(run)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        proc_s, rows = float(out[0]), int(out[1])
        base_s, base_n = _baseline(mcap, 500_000)
        h5 = run / "run.h5"
        real_s = args.minutes * 60
        print(
            f"recorded {frames} frames ({args.minutes:g} min at {BUS_RATE:,.0f} frames/s) in "
            f"{gen_s:.1f} s: MCAP {mcap.stat().st_size / 1e6:.1f} MB"
        )
        print(f"process: {rows} samples in {proc_s:.2f} s -> HDF5 {h5.stat().st_size / 1e6:.1f} MB")
        print(f"  {frames / proc_s:,.0f} frames/s; ratio to real time {real_s / proc_s:.0f}x")
        print(f"  one hour (28.8 M frames) extrapolated: {proc_s * 60 / args.minutes:.1f} s")
        print(f"  peak RSS of the process child: {rss_mb:.0f} MB")
        print(
            f"  baseline python mcap NonSeekingReader, read only: {base_n / base_s:,.0f} frames/s"
            f" -> process is {frames / proc_s / (base_n / base_s):.1f}x its speed"
        )


if __name__ == "__main__":
    main()
