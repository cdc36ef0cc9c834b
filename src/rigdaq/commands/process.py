"""``rigdaq process RUN [--calibration DIR]``: re-derive a run's HDF5 file from its MCAP."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser("process", help="re-derive a run's HDF5 file from its MCAP")
    p.add_argument("run", help="run directory, e.g. recordings/20261214-010203-a1b2c3")
    p.add_argument("--calibration", metavar="DIR", help="calibration directory to use instead")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigdaq.record.process import process_run

    res = process_run(args.run, args.calibration)
    lost = res.link_health.get("frames_lost", 0)
    print(f"wrote {res.path}: {res.rows} samples from {res.frames} frames, {lost} frames lost")
    if res.truncated_source:
        print("note: the MCAP is unfinished (crashed run); run `rigdaq recover` first to keep it")
    return 0
