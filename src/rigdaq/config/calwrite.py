"""Writing calibration records: the previous values move into the history, never lost."""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rigdaq.config.calibration import SCHEMA, CellCalibration, HistoryEntry, load_calibration


@dataclass(frozen=True)
class CalibrationChange:
    """Old and new values of a cell's record, for showing before anything is written."""

    cell: str
    old_modulus: float | None
    new_modulus: float
    old_stiffness: float | None
    new_stiffness: float

    @property
    def stiffness_change(self) -> float | None:
        """Relative change of E*A (new / old - 1), None without an old modulus."""
        if self.old_stiffness is None:
            return None
        return self.new_stiffness / self.old_stiffness - 1.0

    def describe(self) -> str:
        old = "none" if self.old_modulus is None else f"{self.old_modulus / 1e9:.3f} GPa"
        ch = self.stiffness_change
        tail = "" if ch is None else f", E*A changes by {ch * 100:+.3f} %"
        return f"{self.cell}: E {old} -> {self.new_modulus / 1e9:.3f} GPa{tail}"


def _quantity_text(value: float | None, unit: str, scale: float) -> str | None:
    return None if value is None else f"{value / scale:.10g} {unit}"


def _history_entry(c: CellCalibration | HistoryEntry) -> dict[str, Any]:
    return {
        "date": c.date,
        "youngs_modulus": _quantity_text(c.youngs_modulus, "GPa", 1e9),
        "area": _quantity_text(c.area, "mm^2", 1e-6),
        "method": c.method,
        "source": c.source,
    }


def proposed_change(path: Path, cell: str, youngs_modulus: float, area: float) -> CalibrationChange:
    """What writing ``youngs_modulus`` would change in ``path`` (which may not exist yet)."""
    old = load_calibration(path) if path.exists() else None
    return CalibrationChange(
        cell=cell,
        old_modulus=old.youngs_modulus if old else None,
        new_modulus=youngs_modulus,
        old_stiffness=old.stiffness if old else None,
        new_stiffness=youngs_modulus * area,
    )


def write_calibration(
    path: Path,
    cell: str,
    youngs_modulus: float,
    area: float,
    *,
    method: str,
    source: str,
    date: str,
    note: str = "",
    area_nominal: bool = False,
    dimensions: tuple[float, float] | None = None,
) -> CellCalibration:
    """Write a new record for ``cell``; the previous one (if any) is appended to its history.

    The file is written to a temporary sibling, validated by reading it back, fsynced and then
    renamed over the old one, so a crash leaves either the old or the new record, never half.
    """
    old = load_calibration(path) if path.exists() else None
    history: list[dict[str, Any]] = []
    if old is not None:
        history = [_history_entry(h) for h in old.history]
        history.append(_history_entry(old))
        if dimensions is None:
            dimensions = old.dimensions
    data: dict[str, Any] = {
        "rigdaq": SCHEMA,
        "cell": cell,
        "youngs_modulus": _quantity_text(youngs_modulus, "GPa", 1e9),
        "area": _quantity_text(area, "mm^2", 1e-6),
    }
    if dimensions is not None:
        data["dimensions"] = [f"{d * 1e3:.6g} mm" for d in dimensions]
    data.update(area_nominal=area_nominal, source=source, date=date, method=method)
    if note:
        data["note"] = note
    data["history"] = history
    text = "# Uni-axial cell calibration record (rigdaq calibration file).\n" + yaml.safe_dump(
        data, sort_keys=False, allow_unicode=True
    )
    # validate under the real file name in a private folder, then rename into place
    with tempfile.TemporaryDirectory(dir=path.parent, prefix=".calwrite-") as tmpdir:
        tmp = Path(tmpdir) / path.name
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        load_calibration(tmp)
        os.replace(tmp, path)
    return load_calibration(path)
