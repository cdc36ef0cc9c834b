"""Simulated hangers: spring force split onto the front and rear 6clc (Kat 2012, Eq 4.1-4.6).

The hanger forces come from rigdaq.analysis.suspension: Model 1 (Eq 4.1, 4.2) for the vertical
split, Model 2 (Eq 4.5, 4.6, with the slope fits Eq 4.3, 4.4 at the spring deflection z) for the
longitudinal forces of the line contact. The deflection z is the actuator displacement (the axle
seat's travel), as in Tables 4.1 and 4.2.

Hanger kinematics with friction (``suspension: friction`` in the simulation file, a Coulomb
coefficient at the line contact; 0 by default): the spring's ends slide outwards along the
contacts while it is compressed and inwards while it extends, so each longitudinal force gains
``mu |Fz|`` outwards while compressing and loses it while extending (:class:`HangerContacts`,
which remembers the direction of motion). Model 2 then misses a hysteresis of ``2 mu |Fz|`` in
Fx that a real hanger shows, as the thesis's hanger validation found (Ch 4).

Each hanger's force is the force FA = (Fx, 0, Fz) applied to its 6clc (Eq A.4): the 6clc axes are
taken so that the hanger forces of Eq 4.1-4.6 act on the cell as written, the same convention as
``rigdaq.analysis.suspension.six_component_loads``, so a model's predicted six-component loads
and the virtual rig's measured ones are directly comparable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.analysis.suspension import hanger_forces
from rigdaq.config.truth import SuspensionTruth

__all__ = ["HangerContacts", "HangerLoads", "hanger_loads"]


@dataclass(frozen=True)
class HangerLoads:
    """Applied forces (n, 3) [N] on the front and rear 6clc, order FAx, FAy, FAz."""

    front: NDArray[np.float64]
    rear: NDArray[np.float64]


def hanger_loads(
    spring_force: ArrayLike, displacement: ArrayLike, suspension: SuspensionTruth
) -> HangerLoads:
    """Forces on both 6clcs for a block of spring forces [N] at displacements [m].

    Examples
    --------
    >>> s = SuspensionTruth(lf=0.51, lr=0.478, longitudinal=False)
    >>> h = hanger_loads([-1000.0], [0.0], s)
    >>> h.front.round(3).tolist(), h.rear.round(3).tolist()
    ([[0.0, 0.0, 483.806]], [[0.0, 0.0, 516.194]])
    """
    fs = np.atleast_1d(np.asarray(spring_force, dtype=np.float64))
    z = np.broadcast_to(np.asarray(displacement, dtype=np.float64), fs.shape)
    h = hanger_forces(fs, suspension.lf, suspension.lr, z if suspension.longitudinal else None)
    zero = np.zeros_like(fs)
    fxf = zero if h.FxF is None else np.asarray(h.FxF, dtype=np.float64)
    fxr = zero if h.FxR is None else np.asarray(h.FxR, dtype=np.float64)
    return HangerLoads(
        front=np.stack([fxf, zero, np.asarray(h.FzF, dtype=np.float64)], axis=-1),
        rear=np.stack([fxr, zero, np.asarray(h.FzR, dtype=np.float64)], axis=-1),
    )


class HangerContacts:
    """The two hanger contacts with friction, block by block (see the module docstring).

    Parameters
    ----------
    suspension : SuspensionTruth
        Spans, Model 2 on or off, and the contact friction coefficient ``friction``.

    Examples
    --------
    >>> s = SuspensionTruth(lf=0.51, lr=0.478, friction=0.1)
    >>> c = HangerContacts(s)
    >>> down = c.loads([-1000.0, -2000.0], [-0.001, -0.002]).front[-1, 0]
    >>> up = c.loads([-1900.0], [-0.0019]).front[-1, 0]
    >>> bool(down > hanger_loads([-2000.0], [-0.002], s).front[0, 0] > up)
    True
    """

    def __init__(self, suspension: SuspensionTruth) -> None:
        self.suspension = suspension
        self._x_last = 0.0
        self._compressing = 1.0

    def _directions(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """+1 while the spring is compressed further (x falling), -1 while it extends."""
        dx = np.diff(np.concatenate([[self._x_last], x]))
        d = -np.sign(dx)
        moving = np.flatnonzero(d)
        filled = np.full(x.shape, self._compressing)
        if moving.size:
            idx = np.maximum.accumulate(np.where(d != 0, np.arange(x.size), -1))
            filled = np.where(idx >= 0, d[np.maximum(idx, 0)], self._compressing)
            self._compressing = float(d[moving[-1]])
        if x.size:
            self._x_last = float(x[-1])
        return filled

    def loads(self, spring_force: ArrayLike, displacement: ArrayLike) -> HangerLoads:
        """Forces on both 6clcs for the next block of spring forces [N] and displacements [m]."""
        z = np.atleast_1d(np.asarray(displacement, dtype=np.float64))
        base = hanger_loads(spring_force, z, self.suspension)
        mu = self.suspension.friction
        if mu == 0.0:
            self._directions(z)
            return base
        d = self._directions(z)
        front, rear = base.front.copy(), base.rear.copy()
        front[:, 0] += d * mu * np.abs(front[:, 2])
        rear[:, 0] -= d * mu * np.abs(rear[:, 2])
        return HangerLoads(front=front, rear=rear)
