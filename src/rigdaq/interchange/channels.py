"""The processed channels of a run's HDF5 file as flat named columns with units, read in blocks.

Every time-series dataset of the run file (one row per sample) becomes one column per
component: ``displacement``, ``cells.L1.force``, ``loads.front.Fx``, ``hangers.FzF``, ...; a
2-D dataset is split by its ``columns`` attribute, and its comma-separated ``units`` give each
column its unit. Tables (steps, tare, ...) and metadata are not columns.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import RecordingError
from rigdaq.record.hdf5_read import H5_READ_ERRORS, damaged

__all__ = ["FIRST", "Column", "RunColumns", "open_columns"]

#: Columns put first (the rest follow in the file's order).
FIRST = ("time", "sample", "complete")


@dataclass(frozen=True)
class Column:
    """One exported column: ``dataset[:, index]`` (index None: a 1-D dataset)."""

    name: str
    unit: str
    description: str
    dataset: str
    index: int | None
    dtype: np.dtype[Any]


class RunColumns:
    """The columns of an open run file; iterate :meth:`blocks` for the values.

    ``start_ns`` is the arrival time [ns since the Unix epoch] of the first sample (``time`` is
    seconds from it).
    """

    def __init__(self, f: h5py.File, path: Path) -> None:
        self.f, self.path = f, path
        if "time" not in f:
            raise RecordingError(f"{path} is not a rigdaq run file (no /time dataset)")
        self.rows = int(f["time"].shape[0])
        self.start_ns = int(f["time"].attrs.get("start_arrival_ns", 0))
        self.columns: list[Column] = []
        f.visititems(self._visit)
        first = {name: k for k, name in enumerate(FIRST)}
        self.columns.sort(key=lambda c: first.get(c.name, len(first)))

    def _visit(self, name: str, obj: Any) -> None:
        if not isinstance(obj, h5py.Dataset) or name.startswith(("meta/", "link_health/")):
            return
        if obj.dtype.kind not in "iuf" or obj.ndim not in (1, 2) or obj.shape[0] != self.rows:
            return
        desc = str(obj.attrs.get("description", ""))
        unit = str(obj.attrs.get("units", ""))
        base = name.replace("/", ".")
        if obj.ndim == 1:
            self.columns.append(Column(base, unit, desc, name, None, obj.dtype))
            return
        parts = str(obj.attrs.get("columns", "")).split(",")
        units = unit.split(",")
        for i in range(obj.shape[1]):
            part = parts[i] if len(parts) == obj.shape[1] else str(i)
            u = units[i] if len(units) == obj.shape[1] else unit
            self.columns.append(Column(f"{base}.{part}", u, desc, name, i, obj.dtype))

    def blocks(self, rows: int = 1 << 16) -> Iterator[dict[str, NDArray[Any]]]:
        """The values, ``rows`` samples at a time: column name -> array."""
        for lo in range(0, self.rows, rows):
            hi = min(self.rows, lo + rows)
            cache: dict[str, NDArray[Any]] = {}
            out = {}
            for c in self.columns:
                if c.dataset not in cache:
                    try:
                        cache[c.dataset] = self.f[c.dataset][lo:hi]
                    except H5_READ_ERRORS as exc:
                        raise damaged(self.path, c.dataset, exc) from None
                v = cache[c.dataset]
                out[c.name] = v if c.index is None else np.ascontiguousarray(v[:, c.index])
            yield out


def open_columns(path: str | Path) -> tuple[h5py.File, RunColumns]:
    """Open a run file for reading; close the returned file when done.

    Raises
    ------
    RecordingError
        The file cannot be opened or is not a run file.
    """
    p = Path(path)
    try:
        f = h5py.File(p, "r")
    except H5_READ_ERRORS as exc:
        raise damaged(p, "", exc) from None
    try:
        return f, RunColumns(f, p)
    except RecordingError:
        f.close()
        raise
    except H5_READ_ERRORS as exc:
        f.close()
        raise damaged(p, "(its structure)", exc) from None
