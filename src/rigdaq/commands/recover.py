"""``rigdaq recover RUN``: a valid MCAP and HDF5 from a run that did not finish (kill -9)."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser("recover", help="recover an unfinished run (valid MCAP + HDF5)")
    p.add_argument("run", help="run directory holding run.mcap.partial")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigdaq.record.losses import DATA_LOST
    from rigdaq.record.recover import recover_run

    report, h5 = recover_run(args.run)
    print(report.summary())
    print(f"wrote {report.target}" + (f" and {h5}" if h5 else ""))
    return DATA_LOST if report.losses else 0
