"""Sequence files (``rigs/sequences/*.yaml``): the steps of a characterisation run."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigdaq.config._reader import Node, file_hash, parse_yaml, read_text
from rigdaq.errors import ConfigError

SCHEMA = "sequence/1"
KINDS = ("tare", "signal", "dwell", "ramp", "hold")
MAX_DURATION = 86400.0
"""[s] longest step (24 h): setpoint histories are built whole before motion, so no step may
size an allocation from an unchecked number."""
MAX_REPEAT = 1000
MAX_SEED = 2**32 - 1


@dataclass(frozen=True)
class StepConfig:
    """One step as written in the file; unused fields are 0 / empty.

    - tare: rest at the start position for ``duration`` and zero every cell (raw data kept).
    - signal: play library signal ``signal`` scaled by ``scale`` about ``offset`` [m],
      ``repeat`` times; a zero check at rest is measured before and after it (zero drift).
    - dwell: stay at the current position for ``duration``.
    - ramp: move smoothly to ``position`` in ``duration``.
    - hold: ramp to ``position`` in ``ramp`` seconds, then hold it for ``duration``.
    """

    kind: str
    duration: float = 0.0
    signal: str = ""
    scale: float = 1.0
    offset: float = 0.0
    repeat: int = 1
    position: float = 0.0
    ramp: float = 0.0
    seed: int | None = None


@dataclass(frozen=True)
class SequenceConfig:
    """A validated sequence file."""

    name: str
    description: str
    steps: tuple[StepConfig, ...]
    path: Path
    sha256: str
    text: str


def _duration(n: Node, name: str, default: float | None = None) -> float:
    value = n.quantity(name, "time", default=default, positive=True)
    if value > MAX_DURATION:
        raise n.error(name, f"a duration of at most {MAX_DURATION:g} s (24 h)")
    return value


def _signal_name(n: Node) -> str:
    value = n.raw("name")  # `name: 1` (a YAML integer) names signal 1
    if isinstance(value, bool) or not isinstance(value, str | int) or len(str(value)) > 64:
        raise n.error("name", "a signal name of the library, such as 1m or 3")
    return str(value)


def _step(n: Node) -> StepConfig:
    kinds = [k for k in n.data if k in KINDS]
    if len(n.data) != 1 or len(kinds) != 1:
        raise ConfigError(
            n.file, n.path, dict(n.data), f"one key naming the step: {', '.join(KINDS)}"
        )
    kind = kinds[0]
    body = n.node(kind) if n.data[kind] is not None else Node(n.file, {}, n.key(kind))
    if kind in ("tare", "dwell"):
        body.only("duration")
        return StepConfig(kind, duration=_duration(body, "duration"))
    if kind == "ramp":
        body.only("position", "duration")
        return StepConfig(
            kind,
            duration=_duration(body, "duration"),
            position=body.quantity("position", "length"),
        )
    if kind == "hold":
        body.only("position", "duration", "ramp")
        return StepConfig(
            kind,
            duration=_duration(body, "duration"),
            position=body.quantity("position", "length"),
            ramp=_duration(body, "ramp", 2.0),
        )
    body.only("name", "scale", "offset", "repeat", "seed")
    repeat = body.integer("repeat", default=1)
    if not 1 <= repeat <= MAX_REPEAT:
        raise body.error("repeat", f"an integer in [1, {MAX_REPEAT}]")
    seed = body.integer("seed") if body.has("seed") else None
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise body.error("seed", f"an integer in [0, {MAX_SEED}]")
    return StepConfig(
        kind,
        signal=_signal_name(body),
        scale=body.quantity("scale", "dimensionless", default=1.0),
        offset=body.quantity("offset", "length", default=0.0),
        repeat=repeat,
        seed=seed,
    )


def parse_sequence(path: Path, data: Any) -> SequenceConfig:
    """Validate a sequence file's YAML content."""
    n = Node(path, data)
    n.only("rigdaq", "name", "description", "steps")
    if n.raw("rigdaq") != SCHEMA:
        raise n.error("rigdaq", f"the schema tag {SCHEMA!r}")
    raw = n.raw("steps")
    if not isinstance(raw, list) or not raw:
        raise n.error("steps", "a non-empty list of steps")
    steps = tuple(_step(Node(path, s, f"steps[{i}]")) for i, s in enumerate(raw))
    return SequenceConfig(
        name=n.text("name"),
        description=n.text("description", default=""),
        steps=steps,
        path=path.resolve(),
        sha256=file_hash(path),
        text=read_text(path),
    )


def load_sequence(path: str | Path) -> SequenceConfig:
    """Read and validate a sequence file."""
    p = Path(path)
    return parse_sequence(p, parse_yaml(p, read_text(p)))
