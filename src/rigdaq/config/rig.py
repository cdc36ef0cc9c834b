"""Rig files (``rigs/*.yaml``): spring, hangers, both 6clcs, amplifiers, limits, the ``can:``
section (:mod:`rigdaq.config.can_section`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.analysis.loaded_length import TABLE_2_1
from rigdaq.config._reader import Node, file_hash, load_yaml
from rigdaq.config.calibration import CellCalibration, load_calibration
from rigdaq.config.can import CanConfig
from rigdaq.config.can_section import check_dbc_references, parse_can
from rigdaq.config.matrix import load_matrix
from rigdaq.config.truth import load_truth
from rigdaq.errors import ConfigError, GeometryError
from rigdaq.loadcell.bridge import BRIDGE_TYPES
from rigdaq.loadcell.sixaxis import CELL_ORDER, SixAxisGeometry

SCHEMA = "rig/1"
SPRINGS = ("multi-leaf", "parabolic")
SETUPS = ("spring-only", "in-service")
HANGER_POSITIONS = TABLE_2_1
"""Kat (2012) Table 2.1 hanger positions by name (one table: the analysis layer's)."""
_GEOMETRY_KEYS = ("dX1y", "dX2y", "dX12z", "dYx", "dYz", "dZ1x", "dZ23x", "dZ2y", "dZ3y")


@dataclass(frozen=True)
class Hangers:
    """Hanger centres from the axle [m]; loaded length L = front + rear (digest Decision)."""

    position: str
    front: float
    rear: float

    @property
    def loaded_length(self) -> float:
        return self.front + self.rear


@dataclass(frozen=True)
class Amplifier:
    """Bridge amplifier settings shared by every cell: gauge factor, Poisson ratio, bridge type."""

    gauge_factor: float
    poisson: float
    bridge: str


@dataclass(frozen=True)
class SixAxisCell:
    """One 6clc: its name (front/rear), geometry and the uni-axial cell at each position.

    ``matrix`` is a fitted 6x6 matrix (``rigdaq calibrate --six-axis``) used instead of the
    geometric Eq A.5 matrix when the rig file names one (``matrix_path``); None otherwise.
    """

    name: str
    geometry: SixAxisGeometry
    cells: tuple[str, ...]  # in CELL_ORDER
    matrix: NDArray[np.float64] | None = field(default=None, compare=False, repr=False)
    matrix_path: Path | None = None

    @property
    def measurement_matrix(self) -> NDArray[np.float64]:
        """The matrix from cell forces to loads in use: the fitted one, else Eq A.5."""
        return self.geometry.matrix if self.matrix is None else self.matrix


@dataclass(frozen=True)
class Limits:
    """Software limits (on top of, never instead of, the rig's hardware interlock)."""

    cell_force: float
    actuator_force: tuple[float, float]
    stroke: tuple[float, float]
    velocity: float
    acceleration: float
    tracking_error: float


@dataclass(frozen=True)
class Rig:
    """A validated rig file with the calibrations of every assigned cell."""

    name: str
    description: str
    spring: str
    setup: str
    hangers: Hangers
    amplifier: Amplifier
    loadcells: tuple[SixAxisCell, ...]
    calibrations: dict[str, CellCalibration]
    limits: Limits
    can: CanConfig
    simulation: Path | None
    calibration_dir: Path
    path: Path
    sha256: str

    @property
    def cells(self) -> tuple[str, ...]:
        """Every assigned cell, front then rear, each in CELL_ORDER."""
        return tuple(c for lc in self.loadcells for c in lc.cells)

    def loadcell(self, name: str) -> SixAxisCell:
        for lc in self.loadcells:
            if lc.name == name:
                return lc
        raise KeyError(name)


def _geometry(n: Node) -> SixAxisGeometry:
    try:
        if "symmetric" in n.data:
            n.only("symmetric")
            s = n.node("symmetric")
            s.only("d1", "d2", "d3")
            return SixAxisGeometry.symmetric(
                *(s.quantity(k, "length", positive=True) for k in ("d1", "d2", "d3"))
            )
        n.only(*_GEOMETRY_KEYS)
        return SixAxisGeometry(**{k: n.quantity(k, "length") for k in _GEOMETRY_KEYS})
    except GeometryError as exc:
        raise ConfigError(n.file, n.path, dict(n.data), f"a usable geometry ({exc})") from None


def _amplifier(amp: Node) -> Amplifier:
    amp.only("gauge_factor", "poisson", "bridge")
    amplifier = Amplifier(
        gauge_factor=amp.quantity("gauge_factor", "dimensionless", positive=True),
        poisson=amp.quantity("poisson", "dimensionless"),
        bridge=amp.text("bridge", default="full-poisson", choices=BRIDGE_TYPES),
    )
    if not 0.0 <= amplifier.poisson < 0.5:
        raise amp.error("poisson", "a Poisson ratio in [0, 0.5)")
    return amplifier


def _hangers(n: Node) -> Hangers:
    n.only("position", "front", "rear")
    pos = n.text("position", default="custom")
    if pos != "custom" and pos not in HANGER_POSITIONS:
        raise n.error("position", f"one of {', '.join(HANGER_POSITIONS)} or custom")
    if pos == "custom" or n.has("front") or n.has("rear"):
        front = n.quantity("front", "length", positive=True)
        rear = n.quantity("rear", "length", positive=True)
        if pos != "custom" and (front, rear) != HANGER_POSITIONS[pos]:
            raise n.error("front", f"the Table 2.1 values {HANGER_POSITIONS[pos]} for {pos}")
        return Hangers(pos, front, rear)
    return Hangers(pos, *HANGER_POSITIONS[pos])


def _limits(n: Node) -> Limits:
    if "spring_force" in n.data:
        raise n.error(
            "spring_force", "the key actuator_force (renamed: it bounds the actuator force)"
        )
    n.only("cell_force", "actuator_force", "stroke", "velocity", "acceleration", "tracking_error")
    return Limits(
        cell_force=n.quantity("cell_force", "force", positive=True),
        actuator_force=n.pair("actuator_force", "force"),
        stroke=n.pair("stroke", "length"),
        velocity=n.quantity("velocity", "velocity", positive=True),
        acceleration=n.quantity("acceleration", "acceleration", positive=True),
        tracking_error=n.quantity("tracking_error", "length", positive=True),
    )


SIMULATION_FILE = (
    "a simulation file (rigs/sim/*.sim.yaml: seed, spring, suspension, actuator, bridge, "
    "six_axis, cells; docs/virtual-rig.md)"
)


def _truth(path: Path) -> None:
    """Refuse a file that is not a virtual rig's simulation truth (``load_truth``)."""
    load_truth(path)


_RIG_KEYS = (
    "rigdaq",
    "name",
    "description",
    "spring",
    "setup",
    "hangers",
    "amplifier",
    "loadcells",
    "limits",
    "can",
    "simulation",
    "calibration_dir",
)


def _loadcells(
    lcs: Node, base: Path, cal_dir: Path
) -> tuple[tuple[SixAxisCell, ...], dict[str, CellCalibration]]:
    """``loadcells: {front, rear}``: each 6clc's geometry, cells (each assigned once, with a
    usable calibration from ``cal_dir``) and fitted matrix, and the cells' calibrations."""
    lcs.only("front", "rear")
    loadcells: list[SixAxisCell] = []
    seen: dict[str, str] = {}
    calibrations: dict[str, CellCalibration] = {}
    for lname in ("front", "rear"):
        lc = lcs.node(lname)
        lc.only("geometry", "cells", "matrix")
        cells_node = lc.node("cells")
        cells_node.only(*CELL_ORDER)
        cells = tuple(cells_node.name(pos) for pos in CELL_ORDER)
        for pos, cell in zip(CELL_ORDER, cells, strict=True):
            key = f"loadcells.{lname}.cells.{pos}"
            if cell.casefold() in seen:  # L2 and l2 are one file on a case-blind file system
                raise ConfigError(
                    lcs.file,
                    key,
                    cell,
                    f"a cell not already assigned (used at {seen[cell.casefold()]})",
                )
            seen[cell.casefold()] = key
            calibrations[cell] = _usable_calibration(lcs.file, key, cell, cal_dir)
        matrix_path = lc.existing_file("matrix", base, "matrix6/1 file")
        loadcells.append(
            SixAxisCell(
                lname,
                _geometry(lc.node("geometry")),
                cells,
                load_matrix(matrix_path) if matrix_path else None,
                matrix_path,
            )
        )
    return tuple(loadcells), calibrations


def _usable_calibration(path: Path, key: str, cell: str, cal_dir: Path) -> CellCalibration:
    """The calibration of ``cell`` (assigned at ``key``), refused without a calibrated Young's
    modulus and area."""
    cal = load_calibration(cal_dir / f"{cell}.yaml")
    if not cal.usable:
        raise ConfigError(
            path,
            key,
            cell,
            f"a cell with a calibrated Young's modulus and area ({cal.path} has "
            f"youngs_modulus={cal.youngs_modulus}, area={cal.area})",
        )
    return cal


def parse_rig(path: Path, data: Any, calibration_dir: Path | None = None) -> Rig:
    """Validate a rig file's YAML content and load the calibrations of the cells it assigns."""
    n = Node(path, data)
    n.only(*_RIG_KEYS)
    if n.raw("rigdaq") != SCHEMA:
        raise n.error("rigdaq", f"the schema tag {SCHEMA!r}")
    base = path.parent
    amplifier = _amplifier(n.node("amplifier"))
    cal_dir = calibration_dir or (base / n.text("calibration_dir", default="../calibration"))
    loadcells, calibrations = _loadcells(n.node("loadcells"), base, cal_dir)
    can_cfg = check_dbc_references(path, parse_can(n.node("can"), base), tuple(calibrations))
    sim = n.parsed_file("simulation", base, SIMULATION_FILE, _truth)
    return Rig(
        name=n.text("name"),
        description=n.text("description", default=""),
        spring=n.text("spring", choices=SPRINGS),
        setup=n.text("setup", choices=SETUPS),
        hangers=_hangers(n.node("hangers")),
        amplifier=amplifier,
        loadcells=loadcells,
        calibrations=calibrations,
        limits=_limits(n.node("limits")),
        can=can_cfg,
        simulation=sim,
        calibration_dir=cal_dir.resolve(),
        path=path.resolve(),
        sha256=file_hash(path),
    )


def load_rig(path: str | Path, calibration_dir: str | Path | None = None) -> Rig:
    """Read and validate a rig file; ``calibration_dir`` overrides the file's own."""
    p = Path(path)
    return parse_rig(p, load_yaml(p), Path(calibration_dir) if calibration_dir else None)
