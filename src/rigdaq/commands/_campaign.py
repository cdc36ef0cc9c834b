"""``rigdaq process --stale|--all|SELECTION`` and ``rigdaq fit --all [SELECTION]``: the campaign
options, the plan from the catalog, and the run on Dask."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from rigdaq.commands._catalog import add_catalog_option, add_selection_options, has_filter
from rigdaq.errors import CampaignError, CatalogError

if TYPE_CHECKING:
    from rigdaq.campaign.runner import Task
    from rigdaq.campaign.tasks import TaskResult
    from rigdaq.catalog.db import Catalog

__all__ = ["add_campaign_options", "fit_campaign", "is_campaign", "process_campaign"]


def add_campaign_options(p: argparse.ArgumentParser, *, stale: bool = False) -> None:
    """``--all``, (``--stale``,) the selection filters, ``--recordings``, ``--scheduler``,
    ``--workers`` and ``--catalog``."""
    g = p.add_argument_group("campaign (one Dask task per run of a catalog selection)")
    g.add_argument("--all", action="store_true", help="every run of the selection")
    if stale:
        g.add_argument("--stale", action="store_true", help="the runs `rigdaq ls --stale` lists")
    g.add_argument(
        "--recordings",
        metavar="DIR",
        help="recordings directory (default recordings; or give DIR in place of RUN)",
    )
    g.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler (tcp://HOST:8786)")
    g.add_argument(
        "--workers", type=int, metavar="N", help="local cluster worker processes (default: cores)"
    )
    add_selection_options(p)
    add_catalog_option(p)


def is_campaign(args: argparse.Namespace) -> bool:
    """True when the options ask for a campaign rather than one run.

    Raises
    ------
    CampaignError
        Both a RUN and a selection, or neither; cluster options without a selection.
    """
    many = bool(args.all or getattr(args, "stale", False) or has_filter(args))
    if many and args.run:
        _recordings_from_run(args)
    if args.recordings is None:
        args.recordings = "recordings"
    if not many and not args.run:
        raise CampaignError("give a RUN directory or a selection (--all, --stale, --rig ...)")
    if not many and (args.scheduler or args.workers is not None):
        raise CampaignError("--scheduler and --workers run a campaign: add --all or a selection")
    return many


def _recordings_from_run(args: argparse.Namespace) -> None:
    """With a selection, the positional DIR names the recordings directory (as ``ls DIR``
    takes it); ``--recordings DIR`` says the same. A run directory there is refused."""
    from pathlib import Path

    from rigdaq.record.run import MCAP_NAME, PARTIAL

    given = Path(args.run)
    if (given / MCAP_NAME).exists() or (given / (MCAP_NAME + PARTIAL)).exists():
        raise CampaignError(
            f"{args.run} is one run: give one RUN, or a selection (--all, --stale, ...) "
            "with the recordings directory"
        )
    if not given.is_dir():
        raise CampaignError(f"{args.run}: no such recordings directory")
    if args.recordings is not None and Path(args.recordings).resolve() != given.resolve():
        raise CampaignError(
            f"two recordings directories: {args.run} and --recordings {args.recordings}"
        )
    args.recordings, args.run = args.run, None


def _progress(text: str) -> None:
    print(text, flush=True)


def _execute(cat: Catalog, tasks: list[Task], args: argparse.Namespace, what: str) -> int:
    from rigdaq.campaign.cluster import campaign_client
    from rigdaq.campaign.runner import run_tasks

    def index(res: TaskResult) -> str:
        if res.entry is None:
            return ""
        try:
            cat.index(res.entry)
        except CatalogError as exc:
            return f"catalog not updated: {exc}"
        return ""

    with campaign_client(args.scheduler, args.workers) as client:
        n = len(client.scheduler_info(n_workers=-1)["workers"])
        where = args.scheduler or "a local cluster"
        _progress(f"{what} {len(tasks)} runs on {where} ({n} workers)")
        outcomes = run_tasks(client, tasks, index, _progress)
    failed = [o for o in outcomes if not o.ok]
    _progress(f"{len(outcomes) - len(failed)} done, {len(failed)} failed; catalog {cat.url}")
    if failed:
        print(f"failed: {', '.join(o.run_id for o in failed)}", file=sys.stderr)
    return 1 if failed else 0


def process_campaign(args: argparse.Namespace) -> int:
    """Reprocess the selected (or stale) runs; a stale run with the directory of its changed
    calibration files (or ``--calibration``). Exit 1 if a run failed."""
    from rigdaq.campaign.runner import Task
    from rigdaq.campaign.tasks import process_task
    from rigdaq.catalog.db import Catalog
    from rigdaq.catalog.location import catalog_url
    from rigdaq.catalog.stale import find_stale
    from rigdaq.commands._catalog import selection_from

    with Catalog(catalog_url(args.catalog, args.recordings)) as cat:
        runs = cat.select(selection_from(args, args.recordings))
        if args.stale:
            stale, missing = find_stale(runs, args.calibration)
            for note in missing:
                print(f"note: {note}", file=sys.stderr)
            plan = [(st.run, str(st.calibration_dir)) for st in stale]
        else:
            plan = [(r, args.calibration) for r in runs]
        if not plan:
            _progress("no runs to process")
            return 0
        tasks = [Task(r.id, process_task, (r.path, cal)) for r, cal in plan]
        return _execute(cat, tasks, args, "processing")


def fit_campaign(args: argparse.Namespace) -> int:
    """Fit ``--model`` to the current processing of every selected run. Exit 1 if one failed.

    Raises
    ------
    CampaignError
        ``--step``, ``--out``, ``--truth`` or ``--force`` given (they name one run).
    """
    from rigdaq.campaign.runner import Task
    from rigdaq.campaign.tasks import fit_task
    from rigdaq.catalog.db import Catalog
    from rigdaq.catalog.location import catalog_url
    from rigdaq.commands._catalog import selection_from

    for opt in ("step", "out", "truth", "force"):
        if getattr(args, opt, None):
            raise CampaignError(f"--{opt}: one run's option; not with --all or a selection")
    with Catalog(catalog_url(args.catalog, args.recordings)) as cat:
        runs = cat.select(selection_from(args, args.recordings))
        if not runs:
            _progress("no runs to fit")
            return 0
        tasks = [Task(r.id, fit_task, (r.path, args.model, args.bootstrap)) for r in runs]
        return _execute(cat, tasks, args, f"fitting {args.model} to")
