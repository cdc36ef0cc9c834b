"""Calibration rig files (``rigs/calibration*.yaml``): one uni-axial cell in series with a
reference load cell in a force-controlled actuator (Kat 2012, App. A.1)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigdaq.config._reader import Node, file_hash, load_yaml
from rigdaq.config.can import CanConfig
from rigdaq.config.can_section import check_dbc_references, parse_can
from rigdaq.config.rig import Amplifier, _amplifier
from rigdaq.config.truth import load_calsim
from rigdaq.errors import ConfigError

if TYPE_CHECKING:
    from rigdaq.signals.definitions import SignalLibrary

SCHEMA = "calrig/1"
CHANNELS = ("cell", "reference")
SIMULATION_FILE = (
    "a calibration-rig simulation file (rigs/sim/calibration.sim.yaml: rigdaq: calsim/1, seed, "
    "bridge, reference, actuator, residual_offset, cells; docs/calibration.md)"
)


def _calsim(path: Path) -> None:
    """Refuse a file that is not a calibration-rig simulation truth (``load_calsim``)."""
    load_calsim(path)


@dataclass(frozen=True)
class Procedure:
    """Settings of ``rigdaq calibrate`` (defaults follow Kat 2012, App. A.1)."""

    zero_return_tolerance: float  # [N] largest |cell - reference| after unloading
    unloaded_below: float  # [N] |reference| below which the chain counts as unloaded
    check_cycles: int  # load/unload cycles of the first zero-return check
    max_shakedown_cycles: int  # give up (refuse the cell) after this many
    shakedown_batch: int  # cycles between zero-return checks during shakedown
    modulus_range: tuple[float, float]  # [Pa] plausible E for steel
    history: SignalLibrary | None = None  # its ``calibration`` signal replaces the built-in one


@dataclass(frozen=True)
class CalibrationRig:
    """A validated calibration rig file."""

    name: str
    description: str
    amplifier: Amplifier
    reference_name: str
    reference_full_scale: float
    force_limits: tuple[float, float]
    procedure: Procedure
    can: CanConfig
    simulation: Path | None
    calibration_dir: Path
    path: Path
    sha256: str


def parse_calibration_rig(path: Path, data: Any) -> CalibrationRig:
    """Validate a calibration rig file's YAML content."""
    n = Node(path, data)
    n.only(*_KEYS)
    if n.raw("rigdaq") != SCHEMA:
        raise n.error("rigdaq", f"the schema tag {SCHEMA!r}")
    base = path.parent
    ref = n.node("reference")
    ref.only("name", "full_scale")
    lim = n.node("limits")
    lim.only("force")
    procedure = _procedure(n.node("procedure"), base)
    can_cfg = _cell_and_reference(path, parse_can(n.node("can"), base))
    check_dbc_references(path, can_cfg)
    sim = n.parsed_file("simulation", base, SIMULATION_FILE, _calsim)
    return CalibrationRig(
        name=n.text("name"),
        description=n.text("description", default=""),
        amplifier=_amplifier(n.node("amplifier")),
        reference_name=ref.text("name"),
        reference_full_scale=ref.quantity("full_scale", "force", positive=True),
        force_limits=lim.pair("force", "force"),
        procedure=procedure,
        can=can_cfg,
        simulation=sim,
        calibration_dir=(base / n.text("calibration_dir", default="../calibration")).resolve(),
        path=path.resolve(),
        sha256=file_hash(path),
    )


_KEYS = (
    "rigdaq",
    "name",
    "description",
    "amplifier",
    "reference",
    "limits",
    "procedure",
    "can",
    "simulation",
    "calibration_dir",
)


def _procedure(p: Node, base: Path) -> Procedure:
    """``procedure:``: the zero-return and shakedown settings and the load history."""
    p.only(
        "zero_return_tolerance",
        "unloaded_below",
        "check_cycles",
        "max_shakedown_cycles",
        "shakedown_batch",
        "modulus_range",
        "history",
    )
    procedure = Procedure(
        zero_return_tolerance=p.quantity("zero_return_tolerance", "force", positive=True),
        unloaded_below=p.quantity("unloaded_below", "force", positive=True),
        check_cycles=p.integer("check_cycles"),
        max_shakedown_cycles=p.integer("max_shakedown_cycles"),
        shakedown_batch=p.integer("shakedown_batch"),
        modulus_range=p.pair("modulus_range", "pressure"),
        history=_history(p, base),
    )
    for key in ("check_cycles", "max_shakedown_cycles", "shakedown_batch"):
        if getattr(procedure, key) < 1:
            raise p.error(key, "an integer >= 1")
    return procedure


def _cell_and_reference(path: Path, can_cfg: CanConfig) -> CanConfig:
    """``can_cfg``, refused unless it has the channels of the cell and of the reference."""
    names = {c.name for c in can_cfg.channels}
    for ch in CHANNELS:
        if ch not in names:
            raise ConfigError(
                path,
                f"can.channels.{ch}",
                "missing",
                "the channel of the "
                + ("cell under calibration" if ch == "cell" else "reference cell"),
            )
    return can_cfg


def _history(p: Node, base: Path) -> SignalLibrary | None:
    """``procedure.history``: a signal library file whose ``calibration`` signal (a force
    history) is the calibration load history instead of the built-in one."""
    from rigdaq.signals.definitions import parse_library

    path = p.existing_file("history", base, "signal library file")
    if path is None:
        return None
    lib = parse_library(load_yaml(path), str(path))
    if "calibration" not in lib.signals:
        raise ConfigError(path, "signals.calibration", None, "the calibration load history")
    return lib


def is_calibration_rig(path: str | Path) -> bool:
    """True where the YAML file at ``path`` carries the calibration rig schema tag (a missing
    or unreadable file is left to the loader that follows to refuse)."""
    p = Path(path)
    if not p.is_file():
        return False
    data = load_yaml(p)
    return isinstance(data, dict) and data.get("rigdaq") == SCHEMA


def load_calibration_rig(path: str | Path) -> CalibrationRig:
    """Read and validate a calibration rig file."""
    p = Path(path)
    return parse_calibration_rig(p, load_yaml(p))
