"""``rigdaq report RUN``: PNG plots and a Markdown summary of a recorded run."""

from __future__ import annotations

import argparse
from typing import Any

from rigdaq.commands.fit import MODEL_NAMES, add_bootstrap_option


def register(sub: Any) -> None:
    p = sub.add_parser("report", help="plots and a Markdown summary of a recorded run")
    p.add_argument("run", help="run directory (recordings/<id>) or its run.h5")
    p.add_argument(
        "--model",
        default="elastic-nonlinear",
        choices=MODEL_NAMES,
        help="EPLS formulation to fit and overlay (default elastic-nonlinear)",
    )
    add_bootstrap_option(p)
    p.add_argument("--step", type=int, help="use only this step (default: the signal steps)")
    p.add_argument("--out", metavar="DIR", help="report directory (default RUN/analysis/report)")
    p.add_argument("--force", action="store_true", help="replace an existing report's files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigdaq.commands._terminal import stderr_progress
    from rigdaq.report.run_report import write_report

    report = write_report(
        args.run,
        model=args.model,
        step=args.step,
        out=args.out,
        force=args.force,
        bootstrap=args.bootstrap,
        progress=stderr_progress("report"),
    )
    print(f"report {report.markdown}")
    for path in report.figures.values():
        print(f"  {path}")
    return 0
