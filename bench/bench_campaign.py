"""Benchmark: a reprocessing campaign (``rigdaq process --all``) on Dask, runs per second with 1
and 2 worker processes, against the same runs processed one after another in this process.

Run ``python bench/bench_campaign.py [--quick] [--seconds S]``. Each run is ``S`` seconds (10
by default) of the shipped rig's bus (500 Hz, 8 frames a sample: 4,000 frames/s) recorded with
the MCAP recorder from synthetic frames. For N = 1, 4, 16, 64 runs (``--quick``: 1, 4, 16) the
campaign's tasks (``rigdaq.campaign.tasks.process_task``, each writing a new processed file and
returning the run's catalog entry, which the client writes to a SQLite catalog) run on a
LocalCluster; the cluster is started and every worker warmed up (numba compiles its kernels
once per process) before the clock starts. The baseline, measured in the same run, is
``process_run`` called in a loop here, without Dask or the catalog.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from _common import RIG

from rigdaq.campaign.cluster import campaign_client
from rigdaq.campaign.runner import Task, run_tasks
from rigdaq.campaign.tasks import TaskResult, process_task
from rigdaq.catalog.db import Catalog
from rigdaq.catalog.location import catalog_url
from rigdaq.config import load_rig
from rigdaq.record.mcap_writer import FrameRecorder
from rigdaq.record.metadata import run_metadata
from rigdaq.record.process import process_run
from rigdaq.record.run import finish_file, new_run
from rigdaq.record.synthetic import SyntheticFrames


def record(root: Path, n: int, seconds: float) -> list[Path]:
    """``n`` runs of ``seconds`` of the shipped rig's bus (MCAP only: ``process`` derives)."""
    rig = load_rig(RIG)
    out = []
    for i in range(n):
        rd = new_run(root)
        gen = SyntheticFrames(rig.can, seed=i)
        with FrameRecorder(rd.mcap_partial, metadata=run_metadata(rig, run_id=rd.id)) as rec:
            for rx, tx in gen.blocks(int(seconds * rig.can.sample_rate), 2000):
                while not rec.put_frames("rig", rx):
                    time.sleep(0.01)
                rec.put_sent("rig", tx)
        finish_file(rd.mcap_partial)
        out.append(rd.path)
    return out


def serial(runs: list[Path]) -> float:
    """Runs per second of process_run in a loop (the baseline)."""
    t0 = time.perf_counter()
    for r in runs:
        process_run(r)
    return len(runs) / (time.perf_counter() - t0)


def campaign(runs: list[Path], warm: list[Path], workers: int, cat: Catalog) -> float:
    """Runs per second of the campaign on a LocalCluster of ``workers`` processes (the
    previous campaign's processed files are removed first: every campaign finds each run
    with its run.h5 only, as a lab's runs mostly are)."""
    for r in runs:
        shutil.rmtree(r / "processed", ignore_errors=True)

    def index(res: TaskResult) -> str:
        if res.entry is not None:
            cat.index(res.entry)
        return ""

    with campaign_client(None, workers) as client:
        for w in client.scheduler_info(n_workers=-1)["workers"]:
            client.submit(process_task, str(warm[0]), None, workers=[w], pure=False).result()
        tasks = [Task(r.name, process_task, (str(r), None)) for r in runs]
        t0 = time.perf_counter()
        outcomes = run_tasks(client, tasks, index, lambda _: None)
        rate = len(runs) / (time.perf_counter() - t0)
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise SystemExit(f"campaign failed: {failed[0].message}")
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 1, 4, 16 only")
    ap.add_argument("--seconds", type=float, default=10.0, help="bus time of one run [s]")
    args = ap.parse_args()
    sizes = (1, 4, 16) if args.quick else (1, 4, 16, 64)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "recordings"
        t0 = time.perf_counter()
        runs = record(root, max(sizes), args.seconds)
        warm = record(Path(tmp) / "warm", 1, args.seconds)
        frames = int(args.seconds * 500 * 8)
        print(
            f"recorded {len(runs)} runs of {args.seconds:g} s ({frames:,} frames each) in "
            f"{time.perf_counter() - t0:.1f} s"
        )
        process_run(warm[0])  # compile the kernels here too
        base = serial(runs[: min(16, len(runs))])
        print(f"baseline: process_run in a loop, {base:.2f} runs/s")
        print(f"{'N':>4} {'1 worker':>12} {'2 workers':>12} {'scaling':>8} {'2w/base':>8}")
        with Catalog(catalog_url(None, root)) as cat:
            for n in sizes:
                one = campaign(runs[:n], warm, 1, cat)
                two = campaign(runs[:n], warm, 2, cat)
                print(
                    f"{n:>4} {one:>8.2f} r/s {two:>8.2f} r/s {two / one:>7.2f}x {two / base:>7.2f}x"
                )
        rig_s = args.seconds * two
        print(f"at N = {sizes[-1]}, 2 workers: {rig_s:.0f} s of rig time processed per second")


if __name__ == "__main__":
    main()
