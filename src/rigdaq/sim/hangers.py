"""Simulated hangers: spring force split onto the front and rear 6clc (Kat 2012, Eq 4.1-4.6).

The hanger forces come from rigdaq.analysis.suspension: Model 1 (Eq 4.1, 4.2) for the vertical
split, Model 2 (Eq 4.5, 4.6, with the slope fits Eq 4.3, 4.4 at the spring deflection z) for the
longitudinal forces of the line contact. The deflection z is the actuator displacement (the axle
seat's travel), as in Tables 4.1 and 4.2.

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
from rigdaq.sim.truth import SuspensionTruth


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
