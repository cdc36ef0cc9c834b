"""Live limits with graded actions (indicate, hold, stop) and hysteresis, evaluated per block.

These are software limits on top of the rig's hardware interlock, never instead of it. Each limit
watches one channel against a band [low, high]; a breach raises the limit's action until the
value is back inside the band by the hysteresis margin, so a noisy signal at the edge does not
chatter. The monitor's action is the most severe active one: stop > hold > indicate > none.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike


class Action(enum.IntEnum):
    """Graded responses, as servo-hydraulic controllers offer them; ordered by severity."""

    NONE = 0
    INDICATE = 1  # report only
    HOLD = 2  # freeze the setpoint where it is
    STOP = 3  # ramp the setpoint back to the start position and end the run


@dataclass(frozen=True)
class Limit:
    """Band [low, high] on ``channel`` with ``action`` and hysteresis ``margin`` (same unit).

    ``absolute`` compares |value| (e.g. per-cell force against 5000 kg in either sign).
    """

    name: str
    channel: str
    low: float
    high: float
    action: Action
    margin: float = 0.0
    absolute: bool = False

    def __post_init__(self) -> None:
        if not self.low < self.high:
            raise ValueError(f"limit {self.name}: low {self.low} must be < high {self.high}")
        if self.margin < 0 or 2 * self.margin >= self.high - self.low:
            raise ValueError(
                f"limit {self.name}: margin {self.margin} must be >= 0 and fit the band"
            )


@dataclass(frozen=True)
class Breach:
    """A limit becoming active: when, which, the value seen and the action taken."""

    time: float
    limit: str
    channel: str
    value: float
    action: Action


@dataclass
class LimitMonitor:
    """Evaluates every limit over blocks of samples; keeps each limit's latched state."""

    limits: tuple[Limit, ...]
    active: dict[str, bool] = field(default_factory=dict)
    breaches: list[Breach] = field(default_factory=list)

    def update(self, t: ArrayLike, channels: dict[str, ArrayLike]) -> Action:
        """Feed one block (times ``t`` and each watched channel's samples); return the action.

        A channel that a limit watches but the block lacks is an error: a limit that silently
        watches nothing is worse than none. NaN samples (lost frames) are skipped here; loss has
        its own link-health limit.
        """
        tt = np.asarray(t, dtype=float)
        for lim in self.limits:
            if lim.channel not in channels:
                raise KeyError(
                    f"limit {lim.name} watches channel {lim.channel!r}, not in the block"
                )
            v = np.asarray(channels[lim.channel], dtype=float)
            v = np.abs(v) if lim.absolute else v
            self._scan(lim, tt, v)
        return self.action

    def _scan(self, lim: Limit, t: np.ndarray, v: np.ndarray) -> None:
        outside = (v < lim.low) | (v > lim.high)
        inside = (v >= lim.low + lim.margin) & (v <= lim.high - lim.margin)
        state = self.active.get(lim.name, False)
        i = 0
        while i < v.size:
            idx = np.flatnonzero((inside if state else outside)[i:])
            if idx.size == 0:
                break
            i += int(idx[0])
            state = not state
            if state:
                self.breaches.append(
                    Breach(float(t[i]), lim.name, lim.channel, float(v[i]), lim.action)
                )
            i += 1
        self.active[lim.name] = state

    @property
    def action(self) -> Action:
        """The most severe action of the limits now active."""
        acts = [lim.action for lim in self.limits if self.active.get(lim.name, False)]
        return max(acts, default=Action.NONE)

    def reason(self) -> str:
        """One line naming the active limits, most severe first."""
        act = sorted(
            (lim for lim in self.limits if self.active.get(lim.name)), key=lambda x: -x.action
        )
        return "; ".join(f"{lim.name} ({lim.action.name.lower()})" for lim in act) or "none"
