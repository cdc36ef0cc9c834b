"""The catalog as the commands use it: ``--catalog URL``, the selection options of ``ls``,
``process`` and ``fit`` (``--rig``, ``--spring``, ``--status``, ``--cell``,
``--calibrated-before``) parsed into a :class:`~rigdaq.catalog.db.Selection`, and
:func:`keep`, what ``rigdaq run``, ``process`` and ``fit`` call after writing a run.

Stdlib only at the top (the commands register these options without importing the database
layer).
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from rigdaq.catalog.location import ENV, FILE_NAME, catalog_url
from rigdaq.errors import CatalogError, RecordingError

if TYPE_CHECKING:
    from rigdaq.catalog.db import Selection

__all__ = [
    "FILTERS",
    "STATUSES",
    "add_catalog_option",
    "add_selection_options",
    "has_filter",
    "keep",
    "run_dir_of",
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


def run_dir_of(path: str | Path) -> Path:
    """The run directory of a run directory, its ``run.h5`` or a ``processed/*.h5`` file."""
    from rigdaq.record.run import HDF5_NAME

    p = Path(path).resolve()
    if p.is_file() or p.name == HDF5_NAME or p.suffix == ".h5":
        p = p.parent
    return p.parent if p.name == "processed" else p


def keep(run: str | Path, catalog: str | None = None, *, out: TextIO | None = None) -> bool:
    """Index ``run`` in the catalog of its recordings directory (or ``catalog``, a URL).

    The recording is already safe when this runs, so a catalog that cannot be reached costs
    nothing: a one-line note on stderr (or ``out``) says how to catch up (``rigdaq catalog
    rebuild``), and False is returned.
    """
    from rigdaq.catalog.db import Catalog

    rd = run_dir_of(run)
    try:
        with Catalog(catalog_url(catalog, rd.parent)) as c:
            c.index_run(rd)
    except (CatalogError, RecordingError) as exc:
        print(
            f"note: run catalog not updated ({exc}); `rigdaq catalog rebuild {rd.parent}` "
            "catches up",
            file=out or sys.stderr,
        )
        return False
    return True
