"""``rigdaq process RUN [--calibration DIR]``: re-derive a run's HDF5 file from its MCAP;
``rigdaq process --stale`` (or ``--all``, a selection): a campaign on Dask."""

from __future__ import annotations

import argparse
from typing import Any

from rigdaq.commands._campaign import add_campaign_options, is_campaign


def register(sub: Any) -> None:
    p = sub.add_parser("process", help="re-derive a run's HDF5 file from its MCAP")
    p.add_argument(
        "run",
        nargs="?",
        help="run directory, e.g. recordings/20261214-010203-a1b2c3 (with a selection: the "
        "recordings directory)",
    )
    p.add_argument("--calibration", metavar="DIR", help="calibration directory to use instead")
    add_campaign_options(p, stale=True)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if is_campaign(args):
        from rigdaq.commands._campaign import process_campaign

        return process_campaign(args)
    from rigdaq.record.losses import DATA_LOST
    from rigdaq.record.process import process_run

    res = process_run(args.run, args.calibration)
    lost = res.link_health.get("frames_lost", 0)
    print(f"wrote {res.path}: {res.rows} samples from {res.frames} frames, {lost} frames lost")
    if res.truncated_source:
        print("note: the MCAP is unfinished (crashed run); run `rigdaq recover` first to keep it")
    from rigdaq.commands._catalog import keep

    keep(res.path, args.catalog)
    if not res.losses:
        return 0
    print(
        f"DATA LOST reading the MCAP: {res.losses.frames_lost} frames over "
        f"{res.losses.seconds_lost:.3f} s (recorded in {res.path.name}:/damage)"
    )
    print("\n".join(res.losses.lines()))
    return DATA_LOST
