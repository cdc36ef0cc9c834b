"""Sequence files (``rigs/sequences/*.yaml``): the steps of a characterisation run."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigdaq.config._reader import Node, file_hash, load_yaml
from rigdaq.errors import ConfigError

SCHEMA = "sequence/1"
KINDS = ("tare", "signal", "dwell", "ramp", "hold")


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
        return StepConfig(kind, duration=body.quantity("duration", "time", positive=True))
    if kind == "ramp":
        body.only("position", "duration")
        return StepConfig(
            kind,
            duration=body.quantity("duration", "time", positive=True),
            position=body.quantity("position", "length"),
        )
    if kind == "hold":
        body.only("position", "duration", "ramp")
        return StepConfig(
            kind,
            duration=body.quantity("duration", "time", positive=True),
            position=body.quantity("position", "length"),
            ramp=body.quantity("ramp", "time", default=2.0, positive=True),
        )
    body.only("name", "scale", "offset", "repeat", "seed")
    repeat = body.integer("repeat", default=1)
    if repeat < 1:
        raise body.error("repeat", "an integer >= 1")
    seed = body.integer("seed") if body.has("seed") else None
    return StepConfig(
        kind,
        signal=str(body.raw("name")),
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
        text=path.read_text(encoding="utf-8"),
    )


def load_sequence(path: str | Path) -> SequenceConfig:
    """Read and validate a sequence file."""
    p = Path(path)
    return parse_sequence(p, load_yaml(p))
