"""``rigdaq stiffness SPRING``: theoretical stiffness of a blade stack, Kat (2012) Appendix B.

Reads a spring file (schema ``spring/1``, see ``springs/multileaf.yaml``) and prints the front
and rear cantilever stiffnesses and their SAE combination (Eq B.5) in the solid and the layered
regime, for each clamping assumption: ideal (the whole clamp rigid), none (clamp length 0) and
intermediate; then the SAE Eq B.3 estimate of the layered regime.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigdaq.errors import ConfigError

if TYPE_CHECKING:
    from rigdaq.config._reader import Node

SCHEMA = "spring/1"
CLAMPINGS = ("ideal", "none", "intermediate")


@dataclass(frozen=True)
class BladeGroup:
    """``count`` identical blades reaching ``front`` and ``rear`` from the axle centre [m]."""

    count: int
    front: float
    rear: float


@dataclass(frozen=True)
class SpringStack:
    """A validated spring file: blade stack, hanger distances and clamp lengths (SI units)."""

    path: Path
    name: str
    youngs_modulus: float
    width: float
    thickness: float
    front: float
    rear: float
    clamp_length: float
    intermediate_clamp: float
    stiffening_factor: float
    blades: tuple[BladeGroup, ...]

    @property
    def blade_count(self) -> int:
        """Number of blades in the stack."""
        return sum(group.count for group in self.blades)

    @property
    def full_length_count(self) -> int:
        """Blades that reach both hangers."""
        return sum(g.count for g in self.blades if g.front >= self.front and g.rear >= self.rear)

    def reaches(self, side: str) -> list[float]:
        """One reach per blade on the ``"front"`` or ``"rear"`` side [m]."""
        return [getattr(g, side) for g in self.blades for _ in range(g.count)]

    def clamp(self, clamping: str) -> float:
        """Clamp length [m] of a clamping assumption (ideal, none, intermediate)."""
        return {"ideal": self.clamp_length, "none": 0.0}.get(clamping, self.intermediate_clamp)


def _reach(node: Node, name: str) -> float:
    from rigdaq.analysis.beam import FULL_LENGTH

    if node.raw(name) == "full":
        return FULL_LENGTH
    return node.quantity(name, "length", positive=True)


def _blades(top: Node) -> tuple[BladeGroup, ...]:
    from rigdaq.config._reader import Node

    items = top.raw("blades")
    if not isinstance(items, list) or not items:
        raise top.error("blades", "a non-empty list of {count, front, rear} blade groups")
    groups = []
    for i, item in enumerate(items):
        node = Node(top.file, item, f"blades[{i}]")
        node.only("count", "front", "rear")
        count = node.integer("count")
        if count < 1:
            raise node.error("count", "an integer >= 1")
        groups.append(BladeGroup(count, _reach(node, "front"), _reach(node, "rear")))
    return tuple(groups)


def parse_spring(path: Path, data: Any) -> SpringStack:
    """Validate the YAML content of a spring file; every refusal is a ConfigError."""
    from rigdaq.config._reader import Node

    top = Node(path, data)
    top.only("rigdaq", "name", "description", "youngs_modulus", "blade", "hangers", "clamp",
             "stiffening_factor", "blades")  # fmt: skip
    if top.raw("rigdaq") != SCHEMA:
        raise top.error("rigdaq", f"the schema tag {SCHEMA!r}")
    blade, hangers, clamp = top.node("blade"), top.node("hangers"), top.node("clamp")
    blade.only("width", "thickness")
    hangers.only("front", "rear")
    clamp.only("length", "intermediate")
    spring = SpringStack(
        path=path,
        name=top.text("name"),
        youngs_modulus=top.quantity("youngs_modulus", "pressure", positive=True),
        width=blade.quantity("width", "length", positive=True),
        thickness=blade.quantity("thickness", "length", positive=True),
        front=hangers.quantity("front", "length", positive=True),
        rear=hangers.quantity("rear", "length", positive=True),
        clamp_length=clamp.quantity("length", "length"),
        intermediate_clamp=clamp.quantity("intermediate", "length"),
        stiffening_factor=top.quantity("stiffening_factor", "dimensionless", positive=True),
        blades=_blades(top),
    )
    _check_geometry(spring, top, clamp)
    return spring


def _check_geometry(spring: SpringStack, top: Node, clamp: Node) -> None:
    half_span = min(spring.front, spring.rear)
    if not 0.0 <= spring.clamp_length < 2.0 * half_span:
        raise clamp.error("length", f"a clamp length in [0, {2 * half_span:g}) m (inside hangers)")
    if not 0.0 <= spring.intermediate_clamp <= spring.clamp_length:
        raise clamp.error("intermediate", f"a length in [0, {spring.clamp_length:g}] m")
    for side in ("front", "rear"):
        reach = max(spring.reaches(side))
        if reach < getattr(spring, side):
            raise ConfigError(spring.path, f"blades.{side}", reach,
                              f"at least one blade reaching the {side} hanger")  # fmt: skip
        blocked = [r for r in spring.reaches(side) if r <= spring.clamp_length / 2]
        if blocked:
            raise ConfigError(spring.path, f"blades.{side}", blocked[0],
                              "blades that reach past the clamp")  # fmt: skip


def load_spring(path: str | Path) -> SpringStack:
    """Read (``yaml.safe_load``) and validate a spring file."""
    from rigdaq.config._reader import load_yaml

    p = Path(path)
    return parse_spring(p, load_yaml(p))


@dataclass(frozen=True)
class StiffnessRow:
    """One line of the table: a clamping assumption and a regime [N/m]."""

    clamping: str
    clamp_length: float
    regime: str
    front: float
    rear: float
    combined: float


def stiffness_rows(spring: SpringStack) -> list[StiffnessRow]:
    """Front, rear and Eq B.5 stiffness for every clamping assumption and regime."""
    from rigdaq.analysis.beam import REGIMES, combine_sae, stack_stiffness

    rows = []
    for clamping in CLAMPINGS:
        clamp = spring.clamp(clamping)
        for regime in REGIMES:
            ka, kb = (
                stack_stiffness(spring.youngs_modulus, spring.width, spring.thickness,
                                spring.reaches(side), clamp / 2, getattr(spring, side), regime)
                for side in ("front", "rear")
            )  # fmt: skip
            keq = combine_sae(ka, kb, spring.front, spring.rear)
            rows.append(StiffnessRow(clamping, clamp, regime, ka, kb, keq))
    return rows


def sae_estimate(spring: SpringStack, clamping: str) -> float:
    """SAE Eq B.3 per half (sum of all blades' I at the clamp), combined by Eq B.5 [N/m]."""
    from rigdaq.analysis.beam import combine_sae, layered_second_moment, sae_layered_stiffness

    clamp = spring.clamp(clamping)
    i_total = layered_second_moment(spring.width, spring.thickness, spring.blade_count)
    ka, kb = (
        sae_layered_stiffness(spring.youngs_modulus, i_total, length - clamp / 2,
                              spring.stiffening_factor)
        for length in (spring.front, spring.rear)
    )  # fmt: skip
    return combine_sae(ka, kb, spring.front, spring.rear)


def report(spring: SpringStack) -> str:
    """The text ``rigdaq stiffness`` prints."""
    lines = [
        f"spring {spring.name} ({spring.path.name}): {spring.blade_count} blades "
        f"({spring.full_length_count} full length), {spring.width * 1e3:g} x "
        f"{spring.thickness * 1e3:g} mm, E {spring.youngs_modulus / 1e9:g} GPa",
        f"hangers: front a = {spring.front * 1e3:g} mm, rear b = {spring.rear * 1e3:g} mm, "
        f"L = {(spring.front + spring.rear) * 1e3:g} mm",
        "Kat (2012) App. B; stiffness magnitudes in kN/m; combined by SAE Eq B.5",
        "clamping      clamp [mm]  regime    front [kN/m]  rear [kN/m]  spring [kN/m]",
    ]
    for row in stiffness_rows(spring):
        lines.append(
            f"{row.clamping:<13} {row.clamp_length * 1e3:10.0f}  {row.regime:<8} "
            f"{row.front / 1e3:13.1f} {row.rear / 1e3:12.1f} {row.combined / 1e3:14.1f}"
        )
    sae = ", ".join(f"{c} {sae_estimate(spring, c) / 1e3:.1f}" for c in CLAMPINGS)
    lines.append(f"SAE Eq B.3 layered (SF {spring.stiffening_factor:g}) [kN/m]: {sae}")
    return "\n".join(lines)


def register(sub: Any) -> None:
    """Add the ``stiffness`` subcommand."""
    p = sub.add_parser("stiffness", help="theoretical solid and layered stiffness of a spring")
    p.add_argument("spring", help="spring file, e.g. springs/multileaf.yaml")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the stiffness table of ``args.spring``."""
    print(report(load_spring(args.spring)))
    return 0
