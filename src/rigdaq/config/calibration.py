"""Calibration records of uni-axial cells: ``calibration/<CELL>.yaml`` as frozen dataclasses."""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigdaq.config._reader import NAME, Node, file_hash, load_yaml
from rigdaq.errors import ConfigError

SCHEMA = "calibration/1"
CELL_NAME = re.compile(rf"^{NAME.pattern}$")
METHODS = ("minimax", "lstsq", "none")
DIMENSION_RANGE = (1e-4, 1.0)
"""[m] a cell's section dimensions: under 0.1 mm a bar cannot carry a strain gauge (the grids
are wider) and over 1 m it is no cell of a spring rig (the whole spring is about that long);
either is a unit slip (1e-300, mm written as m)."""
AREA_TOLERANCE = 0.02
"""Relative difference allowed between ``area`` and Dim1 x Dim2: micrometer readings to 0.01 mm
of a 10 mm section round the product by about 0.2 %, a wrong cell or unit is off by far more."""
FUTURE_DAYS = 1
"""A calibration date may be at most this many days after today (UTC): time zones, not more."""


@dataclass(frozen=True)
class HistoryEntry:
    """A previous calibration of the cell, kept when a new one replaces it."""

    date: str
    youngs_modulus: float | None
    area: float
    method: str
    source: str


@dataclass(frozen=True)
class CellCalibration:
    """One uni-axial cell's calibration (Kat 2012, App. A.1, Tables A.1 and A.3).

    ``youngs_modulus`` [Pa] is None where the cell was never calibrated (L11 in the thesis);
    ``area_nominal`` marks an area that was not measured (L1: nominal 10 x 10 mm section — only
    E A matters, and E was fitted with some area). ``stiffness`` is E A [N].
    """

    cell: str
    youngs_modulus: float | None
    area: float
    dimensions: tuple[float, float] | None
    area_nominal: bool
    source: str
    date: str
    method: str
    history: tuple[HistoryEntry, ...]
    path: Path
    sha256: str

    @property
    def stiffness(self) -> float | None:
        """E A [N], or None without a modulus."""
        return None if self.youngs_modulus is None else self.youngs_modulus * self.area

    @property
    def usable(self) -> bool:
        """True when the cell has a modulus and a positive area."""
        return self.youngs_modulus is not None and self.area > 0


def _date(node: Node, name: str) -> str:
    """A calibration date, not later than :data:`FUTURE_DAYS` after today (UTC)."""
    latest = dt.datetime.now(dt.UTC).date() + dt.timedelta(days=FUTURE_DAYS)
    return node.date(name, latest)


def _dimensions(n: Node, area: float) -> tuple[float, float] | None:
    """Dim1, Dim2 of the section, which must give ``area`` within :data:`AREA_TOLERANCE`."""
    if not n.has("dimensions"):
        return None
    d1, d2 = n.quantities("dimensions", "length", 2, DIMENSION_RANGE)
    if abs(area - d1 * d2) > AREA_TOLERANCE * d1 * d2:
        raise n.error(
            "area",
            f"the section of its dimensions, {d1 * 1e3:.4g} mm x {d2 * 1e3:.4g} mm = "
            f"{d1 * d2 * 1e6:.4g} mm^2, within {AREA_TOLERANCE:.0%}",
        )
    return d1, d2


def _modulus(node: Node, name: str) -> float | None:
    if node.data.get(name) is None:
        if name not in node.data:
            raise node.error(name, "a Young's modulus in Pa (or null if never calibrated)")
        return None
    return node.quantity(name, "pressure", positive=True)


def _history(node: Node) -> tuple[HistoryEntry, ...]:
    raw = node.data.get("history") or []
    if not isinstance(raw, list):
        raise node.error("history", "a list of earlier calibrations")
    out = []
    for i, item in enumerate(raw):
        h = Node(node.file, item, f"history[{i}]")
        h.only("date", "youngs_modulus", "area", "method", "source")
        out.append(
            HistoryEntry(
                date=_date(h, "date"),
                youngs_modulus=_modulus(h, "youngs_modulus"),
                area=h.quantity("area", "area", positive=True),
                method=h.text("method", choices=METHODS),
                source=h.text("source"),
            )
        )
    return tuple(out)


def parse_calibration(path: Path, data: Any) -> CellCalibration:
    """Validate the YAML content of a calibration file."""
    n = Node(path, data)
    n.only(
        "rigdaq",
        "cell",
        "youngs_modulus",
        "area",
        "dimensions",
        "area_nominal",
        "source",
        "date",
        "method",
        "note",
        "history",
    )
    if n.raw("rigdaq") != SCHEMA:
        raise n.error("rigdaq", f"the schema tag {SCHEMA!r}")
    cell = n.text("cell")
    if not CELL_NAME.match(cell):
        raise n.error("cell", "a cell name such as L4")
    if path.stem != cell:
        raise n.error("cell", f"the file's own name {path.stem!r}")
    area = n.quantity("area", "area", positive=True)
    dims = _dimensions(n, area)
    method = n.text("method", choices=METHODS)
    return CellCalibration(
        cell=cell,
        youngs_modulus=_modulus(n, "youngs_modulus"),
        area=area,
        dimensions=dims,
        area_nominal=n.flag("area_nominal", False),
        source=n.text("source"),
        date=_date(n, "date"),
        method=method,
        history=_history(n),
        path=path,
        sha256=file_hash(path),
    )


def load_calibration(path: str | Path) -> CellCalibration:
    """Read and validate ``calibration/<CELL>.yaml``."""
    p = Path(path)
    return parse_calibration(p, load_yaml(p))


def load_calibration_dir(directory: str | Path, cells: list[str]) -> dict[str, CellCalibration]:
    """Read the calibrations of ``cells`` from ``directory`` (``<CELL>.yaml`` each)."""
    d = Path(directory)
    if not d.is_dir():
        raise ConfigError(d, "", "missing directory", "a calibration directory")
    return {c: load_calibration(d / f"{c}.yaml") for c in cells}
