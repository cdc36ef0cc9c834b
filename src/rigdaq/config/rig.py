"""Rig files (``rigs/*.yaml``): spring, hangers, both 6clcs, amplifiers, limits, CAN section."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.analysis.loaded_length import TABLE_2_1
from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.config._reader import Node, check_name, file_hash, load_yaml
from rigdaq.config.calibration import CellCalibration, load_calibration
from rigdaq.config.can import BusConfig, CanConfig, ChannelSource, SetpointConfig
from rigdaq.config.canopen import canopen_bus, canopen_channels
from rigdaq.config.matrix import load_matrix
from rigdaq.config.truth import load_truth
from rigdaq.errors import ConfigError, GeometryError
from rigdaq.loadcell.bridge import BRIDGE_TYPES
from rigdaq.loadcell.sixaxis import CELL_ORDER, SixAxisGeometry
from rigdaq.loadcell.units import CELL_UNITS, CellInput, cell_input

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


def _cell_value(n: Node, key: str, value: Any) -> tuple[float, str]:
    """'<number> <unit>' with a cell unit (V/V, mV/V, uV/V, m/m, um/m, ue, N, kN)."""
    parts = str(value).split()
    if len(parts) != 2 or parts[1] not in CELL_UNITS or not _number(parts[0]):
        raise ConfigError(
            n.file, key, value, f"'<number> <unit>' with unit {', '.join(CELL_UNITS)}"
        )
    return float(parts[0]), parts[1]


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _two_point(n: Node) -> CellInput:
    """``scale: {digits: [d1, d2], value: [v1, v2]}``: amplifier digits to a cell quantity,
    value = v1 + (d - d1) (v2 - v1) / (d2 - d1), both values in units of one quantity."""
    n.only("digits", "value")
    digits, values = n.raw("digits"), n.raw("value")
    ok = isinstance(digits, list) and len(digits) == 2 and all(_number(str(d)) for d in digits)
    if not ok or float(digits[0]) == float(digits[1]):
        raise n.error("digits", "two different digit readings [d1, d2]")
    if not isinstance(values, list) or len(values) != 2:
        raise n.error("value", "two values [v1, v2] such as [0 mV/V, 2 mV/V]")
    (v1, u1), (v2, u2) = (_cell_value(n, n.key(f"value.{i}"), v) for i, v in enumerate(values))
    (q1, f1), (q2, f2) = CELL_UNITS[u1], CELL_UNITS[u2]
    if q1 != q2:
        raise n.error("value", f"two values of one quantity (got {q1} and {q2})")
    d1, d2 = float(digits[0]), float(digits[1])
    gain = (v2 * f2 - v1 * f1) / (d2 - d1)
    return CellInput(q1, gain, v1 * f1 - gain * d1)


def _framing(bus: Node) -> tuple[list[tuple[str, str]], list[tuple[str, str]], list[str]]:
    """``framing: {MESSAGE: {counter: SIGNAL} | {sync: SYNC_MESSAGE} | time}`` of one bus:
    (message, counter) pairs, (message, SYNC message) pairs, timed messages."""
    counters: list[tuple[str, str]] = []
    syncs: list[tuple[str, str]] = []
    timed: list[str] = []
    if not bus.has("framing"):
        return counters, syncs, timed
    node = bus.node("framing")
    for message in node.data:
        if node.data[message] == "time":
            timed.append(str(message))
            continue
        if not isinstance(node.data[message], dict) or len(node.data[message]) != 1:
            raise node.error(str(message), "time, {counter: SIGNAL} or {sync: MESSAGE}")
        m = node.node(str(message))
        m.only("counter", "sync")
        if m.has("counter"):
            counters.append((str(message), m.text("counter")))
        else:
            syncs.append((str(message), m.text("sync")))
    return counters, syncs, timed


def _can(n: Node, base: Path) -> CanConfig:
    n.only("sample_rate", "buses", "channels", "setpoint")
    buses_node = n.node("buses")
    buses = []
    for name in buses_node.data:
        check_name(n.file, buses_node.key(str(name)), name, "bus name")
        b = buses_node.node(str(name))
        b.only("interface", "channel", "bitrate", "fd", "dbc", "framing", "produce_sync", "canopen")
        dbc = b.existing_file("dbc", base, "DBC file")
        if dbc is None:
            raise b.error("dbc", "a DBC file")
        bitrate = b.quantity("bitrate", "bitrate", positive=True)
        counters, syncs, timed = _framing(b)
        nodes, pdo_decoder, pdo_syncs = canopen_bus(b, base, dbc)
        buses.append(
            BusConfig(
                name=str(name),
                interface=b.text("interface", choices=_interfaces()),
                channel=str(b.raw("channel")),
                bitrate=int(bitrate),
                fd=b.flag("fd", False),
                dbc=dbc,
                counters=tuple(counters),
                decoder=pdo_decoder or BlockDecoder.cached(dbc),
                syncs=tuple(syncs + pdo_syncs),
                timed=tuple(timed),
                produce_sync=b.text("produce_sync", default=""),
                canopen=nodes,
            )
        )
    if not buses:
        raise n.error("buses", "at least one bus")
    names = [b.name for b in buses]
    ch_node = n.node("channels")
    channels = []
    for cname in ch_node.data:
        check_name(n.file, ch_node.key(str(cname)), cname, "channel name")
        c = ch_node.node(str(cname))
        c.only("bus", "message", "signal", "scale")
        source = ChannelSource(
            name=str(cname),
            bus=c.text("bus", choices=tuple(names)),
            message=c.text("message"),
            signal=c.text("signal"),
        )
        if c.has("scale"):
            source = dataclasses.replace(source, input=_two_point(c.node("scale")))
        channels.append(source)
    channels = canopen_channels(n.file, buses, channels)
    sp = n.node("setpoint")
    sp.only("bus", "message", "rate")
    return CanConfig(
        buses=tuple(buses),
        channels=tuple(channels),
        setpoint=SetpointConfig(
            bus=sp.text("bus", choices=tuple(names)),
            message=sp.text("message"),
            rate=sp.quantity("rate", "frequency", positive=True),
        ),
        sample_rate=n.quantity("sample_rate", "frequency", positive=True),
    )


def _interfaces() -> tuple[str, ...]:
    """python-can's interface names (``can.interfaces.VALID_INTERFACES``)."""
    from can.interfaces import VALID_INTERFACES

    return tuple(sorted(VALID_INTERFACES))


def _check_dbc_references(path: Path, can_cfg: CanConfig, cells: Sequence[str] = ()) -> CanConfig:
    """Every channel, counter and the setpoint must name a message and signal of its bus's DBC
    (by name where unique, else by key, id or NODE.NAME) that rigdaq can decode, each cell's
    signal a cell unit (or digits with a ``scale``) and the actuator's its SI unit; returns the
    configuration with each cell's input taken from its unit."""
    refs: list[tuple[str, str, str, str | None]] = [
        (f"can.channels.{c.name}", c.bus, c.message, c.signal) for c in can_cfg.channels
    ]
    refs += [
        (f"can.buses.{b.name}.framing.{m}", b.name, m, sig)
        for b in can_cfg.buses
        for m, sig in b.counters
    ]
    refs += [
        (f"can.buses.{b.name}.framing.{m}", b.name, m, None) for b in can_cfg.buses for m in b.timed
    ]
    for b in can_cfg.buses:
        if b.produce_sync:
            refs.append((f"can.buses.{b.name}.produce_sync", b.name, b.produce_sync, None))
        for m, sync in b.syncs:
            refs.append((f"can.buses.{b.name}.framing.{m}", b.name, m, None))
            refs.append((f"can.buses.{b.name}.framing.{m}.sync", b.name, sync, None))
    refs.append(("can.setpoint", can_cfg.setpoint.bus, can_cfg.setpoint.message, None))
    units: dict[str, str] = {}
    for key, bus, message, signal in refs:
        dec = can_cfg.bus(bus).codec()
        try:
            layout = dec.resolve(message, signal)
        except ConfigError as exc:
            why = f"a message of bus {bus}'s DBC rigdaq can decode ({exc})"
            raise ConfigError(path, f"{key}.message", message, why) from None
        if signal is not None and signal not in [s.name for s in layout.signals]:
            raise ConfigError(path, f"{key}.signal", signal, f"a signal of message {layout.key}")
        if signal is not None:
            units[key] = layout.signal(signal).unit
    channels = []
    for c in can_cfg.channels:
        unit = units[f"can.channels.{c.name}"]
        where = f"can.channels.{c.name}.signal"
        source, hint = _signal_source(can_cfg.bus(c.bus), c.message)
        what = f"{c.message}.{c.signal} of {source}, unit {unit!r}"
        if c.name in cells and c.input == CellInput():
            if unit not in CELL_UNITS:
                units_ok = ", ".join(CELL_UNITS)
                raise ConfigError(path, where, what, f"a cell unit ({units_ok}){hint} or a scale")
            c = dataclasses.replace(c, input=cell_input(unit))
        elif c.name in cells and unit not in DIGIT_UNITS:
            raise ConfigError(path, where, what, f"digits (unit {DIGIT_UNITS}) for a scale")
        elif c.name in ACTUATOR_UNITS and unit != ACTUATOR_UNITS[c.name]:
            raise ConfigError(path, where, what, f"unit {ACTUATOR_UNITS[c.name]!r}")
        channels.append(c)
    return dataclasses.replace(can_cfg, channels=tuple(channels))


def _signal_source(bus: BusConfig, message: str) -> tuple[str, str]:
    """Where the signals of ``message`` on ``bus`` come from, for an error: the EDS of the
    CANopen node whose TPDO it is (with where its unit goes), else the bus's DBC."""
    for n in bus.canopen:
        if any(message == n.message(t.number) for t in n.tpdos):
            keys = ", in the EDS entry's Unit and Factor keys (Unit=mV/V, Factor=0.000001)"
            return f"{n.eds.name} (CANopen node {n.name})", keys
    return bus.dbc.name, ""


#: DBC units of an amplifier's raw digits, the only ones a two-point ``scale`` applies to.
DIGIT_UNITS = ("", "digits", "digit", "counts", "-")
#: The actuator channels pass through unconverted: their DBC unit must be the SI one.
ACTUATOR_UNITS = {"displacement": "m", "actuator_force": "N"}
SIMULATION_FILE = (
    "a simulation file (rigs/sim/*.sim.yaml: seed, spring, suspension, actuator, bridge, "
    "six_axis, cells; docs/virtual-rig.md)"
)


def _truth(path: Path) -> None:
    """Refuse a file that is not a virtual rig's simulation truth (``load_truth``)."""
    load_truth(path)


def parse_rig(path: Path, data: Any, calibration_dir: Path | None = None) -> Rig:
    """Validate a rig file's YAML content and load the calibrations of the cells it assigns."""
    n = Node(path, data)
    n.only(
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
    if n.raw("rigdaq") != SCHEMA:
        raise n.error("rigdaq", f"the schema tag {SCHEMA!r}")
    base = path.parent
    amplifier = _amplifier(n.node("amplifier"))
    cal_dir = calibration_dir or (base / n.text("calibration_dir", default="../calibration"))
    lcs = n.node("loadcells")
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
                    path,
                    key,
                    cell,
                    f"a cell not already assigned (used at {seen[cell.casefold()]})",
                )
            seen[cell.casefold()] = key
            cal = load_calibration(cal_dir / f"{cell}.yaml")
            if not cal.usable:
                raise ConfigError(
                    path,
                    key,
                    cell,
                    f"a cell with a calibrated Young's modulus and area ({cal.path} has "
                    f"youngs_modulus={cal.youngs_modulus}, area={cal.area})",
                )
            calibrations[cell] = cal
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
    can_cfg = _check_dbc_references(path, _can(n.node("can"), base), tuple(calibrations))
    sim = n.parsed_file("simulation", base, SIMULATION_FILE, _truth)
    return Rig(
        name=n.text("name"),
        description=n.text("description", default=""),
        spring=n.text("spring", choices=SPRINGS),
        setup=n.text("setup", choices=SETUPS),
        hangers=_hangers(n.node("hangers")),
        amplifier=amplifier,
        loadcells=tuple(loadcells),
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
