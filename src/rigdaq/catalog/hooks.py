"""What ``rigdaq run``, ``process``, ``fit`` and ``import`` call after writing a run: index it.

The recording is already safe when this runs, so a catalog that cannot be reached costs
nothing: a one-line note on stderr says how to catch up (``rigdaq catalog rebuild``).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

from rigdaq.catalog.db import Catalog
from rigdaq.catalog.location import catalog_url
from rigdaq.errors import CatalogError, RecordingError
from rigdaq.record.run import HDF5_NAME

__all__ = ["keep", "run_dir_of"]


def run_dir_of(path: str | Path) -> Path:
    """The run directory of a run directory, its ``run.h5`` or a ``processed/*.h5`` file."""
    p = Path(path).resolve()
    if p.is_file() or p.name == HDF5_NAME or p.suffix == ".h5":
        p = p.parent
    return p.parent if p.name == "processed" else p


def keep(run: str | Path, catalog: str | None = None, *, out: TextIO | None = None) -> bool:
    """Index ``run`` in the catalog of its recordings directory (or ``catalog``, a URL).

    Returns False (after the note) when the catalog could not be updated.
    """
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
