"""Simulation truth of the virtual rig: spring, suspension, actuator, bridges and cells, from YAML.

The truth is what the simulated hardware *is*; rigdaq's calibration records say what the software
*believes*. They are kept apart on purpose: the truth is read from a simulation file
(``rigs/sim/*.sim.yaml``, named by a rig file's ``simulation:`` key), never from ``calibration/``,
so a calibration run on the virtual rig can discover that a record is wrong.

The file's sections (all SI, compression negative; ``docs/virtual-rig.md`` documents each value):
``seed``; ``spring`` (EPLS ``model``, ``k``, ``kL``, ``kUL``, ``fy``); ``suspension`` (``lf``,
``lr``, ``longitudinal``); ``actuator`` (servo lag, rate limit, stroke, watchdog times, sensor
noise); ``bridge`` (type, gauge factor, Poisson ratio, noise, overload level); ``six_axis``
(``front`` and ``rear``: ``geometry`` d1, d2, d3, application ``point``, ``cells`` in the order
X1, X2, Y, Z1, Z2, Z3); ``cells`` (true ``youngs_modulus``, ``area`` and ``zero_offset`` of each).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

from rigdaq.config._reader import Node, load_yaml
from rigdaq.errors import ConfigError
from rigdaq.loadcell.bridge import BRIDGE_TYPES

SPRING_MODELS = ("elastic-linear", "elastic-nonlinear", "bouc-wen", "stick-slip")
"""Spring plants: the two EPLS formulations (:mod:`rigdaq.sim.plant`) and two of another kind
(:mod:`rigdaq.sim.springs`), so a fit can meet a truth that is not its own model."""
CELL_POSITIONS = ("X1", "X2", "Y", "Z1", "Z2", "Z3")


@dataclass(frozen=True)
class SpringTruth:
    """EPLS parameters of the simulated spring (Kat 2012, Ch 3): stiffnesses [N/m], ``fy`` [-]."""

    model: str
    k: float
    kL: float
    kUL: float
    fy: float | None = None


@dataclass(frozen=True)
class BoucWenTruth:
    """A Bouc-Wen spring (:class:`rigdaq.sim.springs.BoucWenSpring`): k [N/m], beta, gamma [1/m]."""

    k: float
    alpha: float
    beta: float
    gamma: float
    model: str = "bouc-wen"


@dataclass(frozen=True)
class StickSlipTruth:
    """A multi-leaf stick-slip stack (:class:`rigdaq.sim.springs.StickSlipSpring`).

    ``k_layered`` [N/m] is the blade stack's layered stiffness (Kat (2012) App. B, ``rigdaq
    stiffness``), ``blades`` the spring file it came from, ``interfaces`` blades - 1.
    """

    k_layered: float
    k_stick: float
    interfaces: int
    friction: float
    preload: float
    blades: str = ""
    model: str = "stick-slip"


AnySpringTruth = SpringTruth | BoucWenTruth | StickSlipTruth


@dataclass(frozen=True)
class SuspensionTruth:
    """Hanger spans [m] from the axle seat, whether longitudinal forces (Eq 4.5/4.6) act, and
    the Coulomb friction coefficient at the hanger contacts (:mod:`rigdaq.sim.hangers`)."""

    lf: float
    lr: float
    longitudinal: bool = True
    friction: float = 0.0


@dataclass(frozen=True)
class ActuatorTruth:
    """Servo dynamics, watchdog times [s] and transducer noise of the simulated actuator."""

    time_constant: float = 0.015
    rate_limit: float = 0.25
    stroke: tuple[float, float] = (-0.125, 0.125)
    heartbeat_timeout: float = 0.05
    counter_timeout: float = 0.1
    displacement_noise: float = 1.0e-6
    force_noise: float = 5.0


@dataclass(frozen=True)
class BridgeTruth:
    """Bridge wiring, gauge factor, Poisson ratio, rms noise and overload level [V/V]."""

    type: str = "full-poisson"
    gauge_factor: float = 2.1
    poisson: float = 0.3
    noise: float = 2.0e-7
    overload: float = 8.0e-3


@dataclass(frozen=True)
class CellTruth:
    """One uni-axial cell as it really is: modulus [Pa], area [m^2], unstrained ratio [V/V]."""

    name: str
    youngs_modulus: float
    area: float
    zero_offset: float = 0.0

    @property
    def stiffness(self) -> float:
        """Axial rigidity E A [N] (force per unit strain, Eq A.1)."""
        return self.youngs_modulus * self.area


@dataclass(frozen=True)
class SixAxisTruth:
    """One simulated 6clc: symmetric geometry [m], application point [m] and its six cells."""

    name: str
    d1: float
    d2: float
    d3: float
    point: tuple[float, float, float]
    cells: tuple[CellTruth, ...]


@dataclass(frozen=True)
class SimTruth:
    """The whole simulation truth of one virtual rig (see the module docstring)."""

    source: str
    seed: int
    spring: AnySpringTruth
    suspension: SuspensionTruth
    actuator: ActuatorTruth
    bridge: BridgeTruth
    front: SixAxisTruth
    rear: SixAxisTruth
    cells: Mapping[str, CellTruth] = field(default_factory=dict)


def load_truth(path: str | Path) -> SimTruth:
    """Read and validate a simulation truth file.

    Quantities may carry units as the rig files do (``"207.09 GPa"``, ``"510 mm"``); plain
    numbers are SI. Stiffnesses are plain numbers in N/m.

    Raises
    ------
    ConfigError
        If the file is missing, is not YAML, has an unknown key, or a value is out of range.
    """
    p = Path(path)
    return truth_from_dict(load_yaml(p), source=p)


def truth_from_dict(data: object, source: str | Path = "<dict>") -> SimTruth:
    """Validate an already-parsed truth mapping (the structure of a ``*.sim.yaml`` file)."""
    root = Node(Path(source), data)
    root.only("seed", "spring", "suspension", "actuator", "bridge", "six_axis", "cells")
    cells = _cells(root.node("cells"))
    six = root.node("six_axis")
    six.only("front", "rear")
    empty = Node(Path(source), {})
    return SimTruth(
        source=str(source),
        seed=_seed(root),
        spring=_spring(root.node("spring")),
        suspension=_suspension(root.node("suspension")),
        actuator=_actuator(root.node("actuator") if root.has("actuator") else empty),
        bridge=_bridge(root.node("bridge") if root.has("bridge") else empty),
        front=_six_axis(six.node("front"), "front", cells),
        rear=_six_axis(six.node("rear"), "rear", cells),
        cells=cells,
    )


def _number(node: Node, name: str, default: float | None = None, positive: bool = True) -> float:
    """A plain number (stiffness, fraction, ratio, modulus of a bridge), SI."""
    if default is not None and name not in node.data:
        return default
    v = node.raw(name)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise node.error(name, "a finite number (YAML needs a signed exponent: 4.5e+6)")
    if positive and not v > 0:
        raise node.error(name, "a number > 0")
    if not positive and v < 0:
        raise node.error(name, "a number >= 0")
    return float(v)


def _seed(root: Node) -> int:
    seed = root.integer("seed", default=0)
    if seed < 0:
        raise root.error("seed", "an integer >= 0")
    return seed


def _spring(node: Node) -> AnySpringTruth:
    model = node.text("model", choices=SPRING_MODELS)
    if model == "bouc-wen":
        return _bouc_wen(node)
    if model == "stick-slip":
        return _stick_slip(node)
    node.only("model", "k", "kL", "kUL", "fy")
    k, kL, kUL = (_number(node, key) for key in ("k", "kL", "kUL"))
    if not k > kL > kUL:
        raise ConfigError(node.file, node.path, (k, kL, kUL), "k > kL > kUL (Kat 2012, Ch 3)")
    fy = None
    if model == "elastic-nonlinear":
        fy = _number(node, "fy")
        if not fy < 1.0:
            raise node.error("fy", "a yield fraction between 0 and 1 (Eq 3.4)")
    return SpringTruth(model=model, k=k, kL=kL, kUL=kUL, fy=fy)


def _bouc_wen(node: Node) -> BoucWenTruth:
    node.only("model", "k", "alpha", "beta", "gamma")
    alpha = _number(node, "alpha", positive=False)
    if alpha > 1.0:
        raise node.error("alpha", "a stiffness ratio in [0, 1]")
    beta = _number(node, "beta", positive=False)
    gamma = node.raw("gamma")
    if isinstance(gamma, bool) or not isinstance(gamma, int | float) or abs(gamma) > beta:
        raise node.error("gamma", f"a number with |gamma| <= beta = {beta!r} [1/m]")
    return BoucWenTruth(k=_number(node, "k"), alpha=alpha, beta=beta, gamma=float(gamma))


def _stick_slip(node: Node) -> StickSlipTruth:
    node.only("model", "k_layered", "k_stick", "interfaces", "friction", "preload", "blades")
    k_layered, k_stick = _number(node, "k_layered"), _number(node, "k_stick")
    if not k_stick >= k_layered:
        raise node.error("k_stick", f"a stiffness >= k_layered = {k_layered!r} [N/m]")
    interfaces = node.integer("interfaces")
    if interfaces < 1:
        raise node.error("interfaces", "an integer >= 1 (blades - 1)")
    preload = node.quantity("preload", "force", default=0.0)
    if preload < 0:
        raise node.error("preload", "a slip force >= 0 [N]")
    return StickSlipTruth(
        k_layered=k_layered,
        k_stick=k_stick,
        interfaces=interfaces,
        friction=_number(node, "friction", positive=False),
        preload=preload,
        blades=node.text("blades", default=""),
    )


def _suspension(node: Node) -> SuspensionTruth:
    node.only("lf", "lr", "longitudinal", "friction")
    return SuspensionTruth(
        lf=node.quantity("lf", "length", positive=True),
        lr=node.quantity("lr", "length", positive=True),
        longitudinal=node.flag("longitudinal", default=True),
        friction=_number(node, "friction", 0.0, positive=False),
    )


def _actuator(node: Node) -> ActuatorTruth:
    base = ActuatorTruth()
    node.only(*(f.name for f in fields(ActuatorTruth)))
    stroke = node.pair("stroke", "length") if node.has("stroke") else base.stroke
    if not stroke[0] < 0.0 < stroke[1]:
        raise node.error("stroke", "[lower, upper] with lower < 0 < upper")

    def q(name: str, dimension: str, positive: bool = True) -> float:
        value = node.quantity(name, dimension, default=getattr(base, name), positive=positive)
        if value < 0:
            raise node.error(name, "a noise level >= 0")
        return value

    return ActuatorTruth(
        time_constant=q("time_constant", "time"),
        rate_limit=q("rate_limit", "velocity"),
        stroke=stroke,
        heartbeat_timeout=q("heartbeat_timeout", "time"),
        counter_timeout=q("counter_timeout", "time"),
        displacement_noise=q("displacement_noise", "length", positive=False),
        force_noise=q("force_noise", "force", positive=False),
    )


def _bridge(node: Node) -> BridgeTruth:
    base = BridgeTruth()
    node.only(*(f.name for f in fields(BridgeTruth)))
    return BridgeTruth(
        type=node.text("type", default=base.type, choices=BRIDGE_TYPES),
        gauge_factor=_number(node, "gauge_factor", base.gauge_factor),
        poisson=_number(node, "poisson", base.poisson),
        noise=_number(node, "noise", base.noise, positive=False),
        overload=_number(node, "overload", base.overload),
    )


def _cells(node: Node) -> dict[str, CellTruth]:
    cells = {}
    for name in node.data:
        e = node.node(str(name))
        e.only("youngs_modulus", "area", "zero_offset")
        cells[str(name)] = CellTruth(
            name=str(name),
            youngs_modulus=e.quantity("youngs_modulus", "pressure", positive=True),
            area=e.quantity("area", "area", positive=True),
            zero_offset=_signed(e, "zero_offset"),
        )
    return cells


def _signed(node: Node, name: str) -> float:
    v = node.data.get(name, 0.0)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise node.error(name, "a finite number (bridge ratio, V/V)")
    return float(v)


def _six_axis(node: Node, name: str, cells: Mapping[str, CellTruth]) -> SixAxisTruth:
    node.only("geometry", "point", "cells")
    geometry = node.node("geometry")
    geometry.only("d1", "d2", "d3")
    point = node.raw("point")
    if not isinstance(point, list) or len(point) != 3:
        raise node.error("point", "[dx, dy, dz], three lengths")
    xyz = [
        node.quantity("point", "length", value=v, key=f"{node.key('point')}[{i}]")
        for i, v in enumerate(point)
    ]
    names = node.raw("cells")
    if not isinstance(names, list) or len(names) != len(CELL_POSITIONS):
        raise node.error("cells", "six cell names in the order X1, X2, Y, Z1, Z2, Z3")
    missing = [n for n in names if n not in cells]
    if missing:
        raise ConfigError(node.file, node.key("cells"), missing, "cells listed under 'cells'")
    d1, d2, d3 = (geometry.quantity(d, "length", positive=True) for d in ("d1", "d2", "d3"))
    return SixAxisTruth(
        name=name,
        d1=d1,
        d2=d2,
        d3=d3,
        point=(xyz[0], xyz[1], xyz[2]),
        cells=tuple(cells[n] for n in names),
    )


CALSIM_SCHEMA = "calsim/1"
"""The schema tag of the calibration rig's simulation file (rigs/sim/calibration.sim.yaml)."""


@dataclass(frozen=True)
class CalSimTruth:
    """The virtual calibration rig as it really is (see the module docstring)."""

    seed: int
    bridge: str
    gauge_factor: float
    poisson: float
    bridge_noise: float
    reference_noise: float
    reference_full_scale: float  # [N] the reference amplifier clips here (inf: never)
    time_constant: float
    rate_limit: float
    offset_initial: float
    offset_decay_cycles: float
    cycle_threshold: float
    cells: dict[str, tuple[float, float]]  # cell -> (E [Pa], A [m^2])
    heartbeat_timeout: float = 0.05  # [s] the actuator's watchdogs (as the leg rig's)
    counter_timeout: float = 0.1


def load_calsim(path: str | Path) -> CalSimTruth:
    """Read ``rigs/sim/calibration.sim.yaml``."""
    p = Path(path)
    n = Node(p, load_yaml(p))
    n.only("rigdaq", "seed", "bridge", "reference", "actuator", "residual_offset", "cells")
    if n.raw("rigdaq") != CALSIM_SCHEMA:
        raise n.error("rigdaq", f"the schema tag {CALSIM_SCHEMA!r}")
    b, r, a, o = (
        n.node("bridge"),
        n.node("reference"),
        n.node("actuator"),
        n.node("residual_offset"),
    )
    b.only("type", "gauge_factor", "poisson", "noise")
    r.only("noise", "full_scale")
    a.only("time_constant", "rate_limit", "heartbeat_timeout", "counter_timeout")
    o.only("initial", "decay_cycles", "cycle_threshold")
    cells_node = n.node("cells")
    cells = {}
    for name in cells_node.data:
        c = cells_node.node(str(name))
        c.only("youngs_modulus", "area")
        cells[str(name)] = (
            c.quantity("youngs_modulus", "pressure", positive=True),
            c.quantity("area", "area", positive=True),
        )
    return CalSimTruth(
        seed=n.integer("seed"),
        bridge=b.text("type"),
        gauge_factor=b.quantity("gauge_factor", "dimensionless", positive=True),
        poisson=b.quantity("poisson", "dimensionless"),
        bridge_noise=b.quantity("noise", "dimensionless"),
        reference_noise=r.quantity("noise", "force"),
        reference_full_scale=(
            r.quantity("full_scale", "force", positive=True) if r.has("full_scale") else math.inf
        ),
        time_constant=a.quantity("time_constant", "time", positive=True),
        rate_limit=a.quantity("rate_limit", "dimensionless", positive=True),
        offset_initial=o.quantity("initial", "force"),
        offset_decay_cycles=o.quantity("decay_cycles", "dimensionless", positive=True),
        cycle_threshold=o.quantity("cycle_threshold", "force", positive=True),
        cells=cells,
        **{
            k: a.quantity(k, "time", positive=True)
            for k in ("heartbeat_timeout", "counter_timeout")
            if a.has(k)
        },
    )
