"""Characterisation programme files (``rigs/sequences/programme/*.yaml``, schema programme/1).

A programme is the thesis's test programme for one spring in one setup (Kat (2012) Ch 2-3): a
list of runs, each a sequence file (a tare and one signal) at a hanger position of Table 2.1,
and the runs the models are fitted to (``training``); every other run at the same position
validates them. ``docs/characterise.md`` describes the shipped programmes.

```yaml
rigdaq: programme/1
name: multi-leaf-spring-only
spring: multi-leaf            # must equal the rig file's spring
setup: spring-only            # and its setup
description: "..."
shortened: false              # true: shortened signals (virtual rig, tests); the report says so
training: [1m, "3"]           # run names
runs:
  - {name: 1m, sequence: runs/signal-1m.yaml, position: Normal}   # position: default the rig's
```
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rigdaq.analysis.loaded_length import TABLE_2_1
from rigdaq.config._reader import Node, load_yaml
from rigdaq.config.sequence import SequenceConfig, load_sequence

__all__ = ["SCHEMA", "Programme", "ProgrammeRun", "default_programme", "load_programme"]

SCHEMA = "programme/1"
PROGRAMME_DIR = Path(__file__).resolve().parents[3] / "rigs" / "sequences" / "programme"


@dataclass(frozen=True)
class ProgrammeRun:
    """One run of a programme: its name, sequence and hanger position (None: the rig's)."""

    name: str
    sequence: SequenceConfig
    position: str | None

    def key(self, rig_position: str) -> str:
        """``<position>/<name>``: how the run is found again among the recorded ones."""
        return f"{self.position or rig_position}/{self.name}"


@dataclass(frozen=True)
class Programme:
    """A validated programme file."""

    name: str
    spring: str
    setup: str
    description: str
    shortened: bool
    training: tuple[str, ...]
    runs: tuple[ProgrammeRun, ...]
    path: Path

    def positions(self, rig_position: str) -> tuple[str, ...]:
        """The hanger positions in the order the programme first visits them."""
        seen: dict[str, None] = {}
        for r in self.runs:
            seen.setdefault(r.position or rig_position, None)
        return tuple(seen)


def _run(n: Node, base: Path) -> ProgrammeRun:
    n.only("name", "sequence", "position")
    position = n.text("position", default="") or None
    if position is not None and position not in TABLE_2_1:
        raise n.error("position", f"a hanger position of Table 2.1: {', '.join(TABLE_2_1)}")
    sequence = n.existing_file("sequence", base, "sequence file")
    if sequence is None:
        raise n.error("sequence", "a sequence file (relative to the programme file)")
    return ProgrammeRun(name=n.text("name"), sequence=load_sequence(sequence), position=position)


def load_programme(path: str | Path) -> Programme:
    """Read and validate a programme file (its sequence files too).

    Raises
    ------
    ConfigError
        Missing file, unknown key, a wrong schema tag, a run or sequence that does not exist,
        a training name that is not a run, or a position not in Table 2.1.
    """
    p = Path(path)
    n = Node(p, load_yaml(p))
    n.only("rigdaq", "name", "spring", "setup", "description", "shortened", "training", "runs")
    if n.raw("rigdaq") != SCHEMA:
        raise n.error("rigdaq", f"the schema tag {SCHEMA!r}")
    raw = n.raw("runs")
    if not isinstance(raw, list) or not raw:
        raise n.error("runs", "a non-empty list of runs")
    base = p.resolve().parent
    runs = tuple(_run(Node(p, r, f"runs[{i}]"), base) for i, r in enumerate(raw))
    training = n.raw("training")
    names = {r.name for r in runs}
    if not isinstance(training, list) or not training or any(str(t) not in names for t in training):
        raise n.error("training", f"a non-empty list of run names ({', '.join(sorted(names))})")
    keys = [(r.position, r.name) for r in runs]
    if len(set(keys)) != len(keys):
        raise n.error("runs", "each run name once per position")
    return Programme(
        name=n.text("name"),
        spring=n.text("spring"),
        setup=n.text("setup"),
        description=n.text("description", default=""),
        shortened=n.flag("shortened", default=False),
        training=tuple(str(t) for t in training),
        runs=runs,
        path=p.resolve(),
    )


def default_programme(spring: str, setup: str, shortened: bool) -> Path:
    """The shipped programme of a spring and setup: ``<spring>-<setup>[-short].yaml``."""
    return PROGRAMME_DIR / f"{spring}-{setup}{'-short' if shortened else ''}.yaml"
