"""What a read of a recording lost: sequence gaps per frame channel and damaged regions.

The recorder numbers every frame channel's messages 0, 1, 2, ... (MCAP ``sequence``), so a
frame lost anywhere between the receive thread and the reader (a refused frame, a damaged
chunk skipped by :class:`~rigdaq.record.mcap_reader.McapRunReader`) shows as a gap: its count
and the time span between the last frame before and the first after. :class:`Losses` gathers
both for ``info``, ``process`` and ``recover``, and their exit status 3.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.record.mcap_records import Damage

__all__ = ["DATA_LOST", "Gap", "Losses", "recovered_damage"]

DATA_LOST = 3
"""Exit status of a command that finished but could not read everything recorded."""


@dataclass(frozen=True)
class Gap:
    """``missing`` messages of ``topic`` after sequence number ``after``, lost between the log
    times ``start_ns`` (the last one kept before) and ``end_ns`` (the first one after)."""

    topic: str
    after: int
    missing: int
    start_ns: int
    end_ns: int


@dataclass
class Losses:
    """Sequence gaps and damaged regions met while reading one recording."""

    gaps: list[Gap] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    _next: dict[str, tuple[int, int]] = field(default_factory=dict, repr=False)

    def add(self, topic: str, sequence: NDArray[np.int64], log_time: NDArray[np.int64]) -> None:
        """Account for a run of messages of ``topic`` (in file order)."""
        if len(sequence) == 0:
            return
        expect, t_before = self._next.get(topic, (0, int(log_time[0])))
        seq = np.concatenate([[expect - 1], sequence])
        t = np.concatenate([[t_before], log_time])
        for j in np.flatnonzero(np.diff(seq) != 1).tolist():
            missing = int(seq[j + 1] - seq[j] - 1)
            if missing > 0:
                self.gaps.append(Gap(topic, int(seq[j]), missing, int(t[j]), int(t[j + 1])))
        self._next[topic] = (int(sequence[-1]) + 1, int(log_time[-1]))

    @property
    def frames_lost(self) -> int:
        """Messages missing from the frame channels' sequences."""
        return sum(g.missing for g in self.gaps)

    @property
    def seconds_lost(self) -> float:
        """[s] of recording spanned by the gaps (overlaps between channels counted once each)."""
        return sum(max(0, g.end_ns - g.start_ns) for g in self.gaps) / 1e9

    def __bool__(self) -> bool:
        return bool(self.gaps or self.damage)

    def lines(self) -> list[str]:
        """What was lost, for the terminal (empty if nothing)."""
        out = [f"  damaged: {d.describe()}" for d in self.damage]
        for g in self.gaps:
            out.append(
                f"  lost {g.missing} messages of {g.topic} after #{g.after} "
                f"({g.start_ns / 1e9:.3f}-{g.end_ns / 1e9:.3f} s)"
            )
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-able copy."""
        return {
            "frames_lost": self.frames_lost,
            "seconds_lost": self.seconds_lost,
            "gaps": [asdict(g) for g in self.gaps],
            "damage": [asdict(d) for d in self.damage],
        }


def recovered_damage(meta: Mapping[str, Mapping[str, str]]) -> list[Damage]:
    """The damaged regions a recovery skipped, from its ``rigdaq.recovery`` record (a
    recovered MCAP no longer holds them, but what they cost stays on record)."""
    try:
        report = json.loads(meta.get("rigdaq.recovery", {}).get("report", "{}"))
        return [
            Damage(
                int(d["offset"]),
                int(d["length"]),
                str(d["reason"])[:160],
                None if d.get("start_ns") is None else int(d["start_ns"]),
                None if d.get("end_ns") is None else int(d["end_ns"]),
            )
            for d in report.get("damage", [])
        ]
    except (ValueError, TypeError, KeyError, AttributeError, RecursionError):
        return [Damage(0, 0, "the rigdaq.recovery record is damaged")]
