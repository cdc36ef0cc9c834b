"""Force histories of the calibration procedure's phases and the samples each phase produced.

Kat (2012), App. A.1: a zero-return check of a few load/unload cycles, shakedown batches of the
shakedown sine (22,300 N about -22,300 N, 0.5 Hz), each ending in a dwell at zero where the
zero-return offset is measured, and the calibration load history (-39,639 N to +19,819.6 N).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rigdaq.signals import make_signal
from rigdaq.signals.force import shakedown_sine

if TYPE_CHECKING:
    from rigdaq.signals.definitions import SignalLibrary

#: [s] rest at the start of a session: the cell's bridge zero (tare) is taken here.
TARE_SECONDS = 1.0
#: [s] dwell at zero after each check cycle and after each shakedown batch.
ZERO_DWELL = 1.0


@dataclass(frozen=True)
class Phase:
    """One phase of the procedure: its name, kind and commanded force per sample [N]."""

    name: str
    kind: str  # tare, check, shakedown, calibration
    command: NDArray[np.float64]


@dataclass(frozen=True)
class PhaseData:
    """What a phase produced: bridge ratio of the cell [V/V] and reference force [N] per sample.

    ``overload`` is the reference amplifier's overload bit; ``sample`` the sample numbers.
    """

    phase: Phase
    sample: NDArray[np.int64]
    ratio: NDArray[np.float64]
    reference: NDArray[np.float64]
    overload: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.sample.size)


def _dwell(rate: float, seconds: float) -> NDArray[np.float64]:
    return np.zeros(max(1, round(seconds * rate)))


def tare_phase(rate: float) -> Phase:
    """Rest at zero force: the unloaded cell's bridge zero."""
    return Phase("tare", "tare", _dwell(rate, TARE_SECONDS))


def cycles_phase(name: str, kind: str, cycles: int, rate: float, *, dwell_each: bool) -> Phase:
    """``cycles`` shakedown-sine cycles, a zero dwell after each (check) or after the last."""
    one = shakedown_sine(rate, cycles=1)[1]
    dwell = _dwell(rate, ZERO_DWELL)
    if dwell_each:
        parts = [np.concatenate([one, dwell])] * cycles
    else:
        parts = [shakedown_sine(rate, cycles=cycles)[1], dwell]
    return Phase(name, kind, np.concatenate(parts))


def calibration_phase(
    rate: float, name: str = "calibration", library: SignalLibrary | None = None
) -> Phase:
    """The calibration load history: the ``calibration`` signal of ``library`` (the rig file's
    ``procedure.history``), by default of the built-in signal library."""
    return Phase(name, "calibration", make_signal("calibration", rate, library)[1])


def dwell_runs(command: NDArray[np.float64], min_samples: int) -> list[tuple[int, int, float]]:
    """(start, stop, level) of every run of a constant command at least ``min_samples`` long."""
    c = np.asarray(command, dtype=float)
    if c.size == 0:
        return []
    edges = np.flatnonzero(np.diff(c) != 0) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [c.size]])
    return [
        (int(a), int(b), float(c[a]))
        for a, b in zip(starts, stops, strict=True)
        if b - a >= min_samples
    ]
