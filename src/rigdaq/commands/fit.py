"""``rigdaq fit RUN [--model M]``: fit an EPLS model to a run; parameters, metrics, truth."""

from __future__ import annotations

import argparse
from typing import Any

from rigdaq.commands._campaign import add_campaign_options, is_campaign

#: The EPLS formulations a command can fit, named as ``rigdaq.analysis.epls.MODELS`` names them
#: (spelled out so that building the parser imports no numerical code; a test pins the two).
MODEL_NAMES = ("elastic-linear", "elastic-nonlinear", "smooth")


def register(sub: Any) -> None:
    p = sub.add_parser("fit", help="fit an EPLS model to a recorded run")
    p.add_argument(
        "run",
        nargs="?",
        help="run directory (recordings/<id>) or its run.h5 (with a selection: the recordings "
        "directory)",
    )
    p.add_argument(
        "--model",
        default="elastic-nonlinear",
        choices=MODEL_NAMES,
        help="EPLS formulation (default elastic-nonlinear)",
    )
    add_bootstrap_option(p)
    p.add_argument("--step", type=int, help="fit only this step (default: the signal steps)")
    p.add_argument(
        "--truth",
        metavar="SIMFILE",
        help="simulation truth to compare with (default: the one the rig names)",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default RUN/analysis)")
    p.add_argument("--force", action="store_true", help="replace fit-<model>.* if they exist")
    add_campaign_options(p)
    p.set_defaults(func=run)


def add_bootstrap_option(p: argparse.ArgumentParser) -> None:
    """``--bootstrap N`` (fit and report): refits over branches for the second sigma."""
    p.add_argument(
        "--bootstrap",
        type=int,
        default=100,
        metavar="N",
        help="bootstrap refits over branches for a second 1-sigma (default 100; 0: none)",
    )


def run(args: argparse.Namespace) -> int:
    if is_campaign(args):
        from rigdaq.commands._campaign import fit_campaign

        return fit_campaign(args)
    from rigdaq.commands._terminal import stderr_progress
    from rigdaq.report.fit_report import fit_run, fit_text, write_fit

    progress = stderr_progress("fit")
    result = fit_run(
        args.run,
        args.model,
        step=args.step,
        truth=args.truth,
        bootstrap=args.bootstrap,
        progress=progress,
    )
    print(fit_text(result))
    for path in write_fit(result, args.out, args.force):
        print(f"wrote {path}")
    from rigdaq.commands._catalog import keep

    keep(result.run.run_dir, args.catalog)
    return 0
