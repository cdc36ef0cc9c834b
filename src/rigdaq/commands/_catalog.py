"""The catalog as the commands use it: ``--catalog URL``, and the selection options of ``ls``,
``process`` and ``fit`` (``--rig``, ``--spring``, ``--status``, ``--cell``,
``--calibrated-before``) parsed into a :class:`~rigdaq.catalog.db.Selection`.

Stdlib only at the top (the commands register these options without importing the database
layer).
"""

from __future__ import annotations

import argparse
import datetime as dt
from typing import TYPE_CHECKING

from rigdaq.catalog.location import ENV, FILE_NAME
from rigdaq.errors import CatalogError

if TYPE_CHECKING:
    from rigdaq.catalog.db import Selection

__all__ = [
    "FILTERS",
    "STATUSES",
    "add_catalog_option",
    "add_selection_options",
    "has_filter",
    "selection_from",
]

STATUSES = ("success", "abort", "fail", "unfinished", "recovered")
FILTERS = ("rig", "spring", "status", "cell", "calibrated_before")


def add_catalog_option(p: argparse.ArgumentParser) -> None:
    """``--catalog URL`` for a command that reads or keeps the catalog."""
    p.add_argument(
        "--catalog",
        metavar="URL",
        help=f"catalog database: sqlite:///FILE or postgresql://USER@HOST:PORT/DB "
        f"(default ${ENV}, else RECORDINGS/{FILE_NAME})",
    )


def add_selection_options(p: argparse.ArgumentParser) -> None:
    """The catalog filters; every one given must hold."""
    g = p.add_argument_group("selection (from the run catalog)")
    g.add_argument("--rig", metavar="NAME", help="runs of this rig (its name: key)")
    g.add_argument("--spring", metavar="TYPE", help="runs of this spring type (multi-leaf, ...)")
    g.add_argument("--status", choices=STATUSES, help="runs that ended so")
    g.add_argument("--cell", metavar="CELL", help="runs whose current processing used this cell")
    g.add_argument(
        "--calibrated-before",
        metavar="DATE",
        help="runs whose calibration of --cell (any cell without it) is dated before "
        "DATE (YYYY-MM-DD)",
    )


def has_filter(args: argparse.Namespace) -> bool:
    """True when any selection option was given."""
    return any(getattr(args, k, None) for k in FILTERS)


def _date(text: str | None) -> str | None:
    if text is None:
        return None
    try:
        return dt.date.fromisoformat(text).isoformat()
    except ValueError:
        raise CatalogError(
            f"--calibrated-before: got {text!r}, expected a date YYYY-MM-DD"
        ) from None


def selection_from(args: argparse.Namespace, root: str) -> Selection:
    """The Selection the options describe, of the runs under ``root``.

    Raises
    ------
    CatalogError
        ``--calibrated-before`` is not a date.
    """
    from rigdaq.catalog.db import Selection

    return Selection(
        root=root,
        rig=args.rig,
        spring=args.spring,
        status=args.status,
        cell=args.cell,
        calibrated_before=_date(args.calibrated_before),
    )
