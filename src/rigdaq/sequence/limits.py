"""Live limits with graded actions (indicate, hold, stop) and hysteresis, evaluated per block.

These are software limits on top of the rig's hardware interlock, never instead of it. Each limit
watches one channel against a band [low, high]; a breach raises the limit's action until the
value is back inside the band by the hysteresis margin, so a noisy signal at the edge does not
chatter. The monitor's action is the most severe active one: stop > hold > indicate > none.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from rigdaq.config.rig import Rig


class Action(enum.IntEnum):
    """Graded responses, as servo-hydraulic controllers offer them; ordered by severity."""

    NONE = 0
    INDICATE = 1  # report only
    HOLD = 2  # freeze the setpoint where it is
    STOP = 3  # ramp the setpoint back to the start position and end the run


@dataclass(frozen=True)
class Limit:
    """Band [low, high] on ``channel`` with ``action`` and hysteresis ``margin`` (same unit).

    ``absolute`` compares |value| with ``high`` only (e.g. per-cell force against 5000 kg in
    either sign); ``low`` is then 0.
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

    def update(self, t: ArrayLike, channels: Mapping[str, ArrayLike]) -> Action:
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
        if lim.absolute:  # |v| against high only: a value near zero is well inside
            outside, inside = v > lim.high, v <= lim.high - lim.margin
        else:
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


WARN_FRACTION = 0.9
"""Each force, stroke and tracking limit first indicates at this fraction of its band."""
HYSTERESIS = 0.02
"""Hysteresis margin as a fraction of each band's width (no chatter on a noisy edge)."""


def _graded(
    name: str, channel: str, lo: float, hi: float, action: Action, absolute: bool = False
) -> tuple[Limit, Limit]:
    margin = HYSTERESIS * (hi - lo)
    # warn at 90 % of each bound measured from rest (0) when rest is inside the band
    centre = 0.0 if absolute or lo < 0.0 < hi else 0.5 * (lo + hi)
    wlo, whi = centre + WARN_FRACTION * (lo - centre), centre + WARN_FRACTION * (hi - centre)
    return (
        Limit(
            f"{name} warning", channel, wlo, whi, Action.INDICATE, margin * WARN_FRACTION, absolute
        ),
        Limit(name, channel, lo, hi, action, margin, absolute),
    )


def rig_limits(
    cells: tuple[str, ...],
    cell_force: float,
    actuator_force: tuple[float, float],
    stroke: tuple[float, float],
    tracking_error: float,
    max_loss_rate: float = 0.01,
    nodes: tuple[str, ...] = (),
) -> tuple[Limit, ...]:
    """The live limits of a characterisation run, graded as servo controllers grade them.

    Per-cell force (|F| <= ``cell_force``), actuator force (channel ``actuator_force``, the
    actuator's load cell) and displacement (stroke): indicate at
    90 % of the band, stop at the band. Tracking error |setpoint - displacement|: indicate at
    90 %, hold at the limit (the servo is not following; freeze and let it catch up). Actuator
    interlock open or tripped: stop. Link loss rate above ``max_loss_rate``: stop. A bus-off
    (the acquisition reopens the bus where the interface allows): indicate; a bus that cannot be
    reopened ends the run as ``fail``. A CANopen node of ``nodes`` that faults (an EMCY, its
    heartbeat lost, leaving OPERATIONAL; channel ``canopen.NODE``): stop, as a link loss.
    """
    out: list[Limit] = []
    for c in cells:
        out += _graded(f"cell {c}", c, 0.0, cell_force, Action.STOP, absolute=True)
    out += _graded("actuator force", "actuator_force", *actuator_force, Action.STOP)
    out += _graded("stroke", "displacement", *stroke, Action.STOP)
    out += _graded(
        "tracking error", "tracking_error", 0.0, tracking_error, Action.HOLD, absolute=True
    )
    out.append(Limit("interlock", "interlock", -0.5, 0.5, Action.STOP))
    out.append(Limit("actuator tripped", "tripped", -0.5, 0.5, Action.STOP))
    out.append(Limit("link loss", "loss_rate", -1.0, max_loss_rate, Action.STOP))
    # a bus-off the acquisition recovered from is reported; the frames it cost count as loss
    out.append(Limit("bus-off", "bus_off", -0.5, 0.5, Action.INDICATE))
    out += [Limit(f"CANopen node {n}", f"canopen.{n}", -0.5, 0.5, Action.STOP) for n in nodes]
    return tuple(out)


def limits_for(rig: Rig, nodes: tuple[str, ...] = ()) -> tuple[Limit, ...]:
    """:func:`rig_limits` of a rig file's ``limits:`` (``nodes``: its CANopen nodes)."""
    lim = rig.limits
    return rig_limits(
        rig.cells, lim.cell_force, lim.actuator_force, lim.stroke, lim.tracking_error, nodes=nodes
    )
