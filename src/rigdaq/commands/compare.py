"""``rigdaq compare RUN``: EPLS formulations and NN emulators side by side, accuracy and speed."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser("compare", help="compare EPLS models and NN emulators on a run")
    p.add_argument("run", help="run directory (recordings/<id>) or its run.h5")
    p.add_argument("--step", type=int, help="use only this step (default: the signal steps)")
    p.add_argument("--train-samples", type=int, default=3000,
                   help="samples the networks train on (decimated; default 3000)")  # fmt: skip
    p.add_argument("--train-iterations", type=int, default=200,
                   help="cap on LM evaluations per network (default 200)")  # fmt: skip
    p.add_argument("--out", metavar="DIR", help="output directory (default RUN/analysis)")
    p.add_argument("--force", action="store_true", help="replace compare.md if it exists")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigdaq.commands._terminal import stderr_progress
    from rigdaq.report.comparison import compare_run, comparison_markdown, write_comparison

    result = compare_run(
        args.run,
        step=args.step,
        train_samples=args.train_samples,
        train_iterations=args.train_iterations,
        progress=stderr_progress("compare"),
    )
    print(comparison_markdown(result))
    print(f"wrote {write_comparison(result, args.out, args.force)}")
    return 0
