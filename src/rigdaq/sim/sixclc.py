"""Simulated six-component load cells: hanger force -> six cell forces -> strains -> bridge ratios.

For an applied force FA at the application point (dx, dy, dz) the six uni-axial cell forces are
the unique solution of Eq A.6 (Kat 2012, App. A.2), computed by
``rigdaq.loadcell.sixaxis.SixAxisGeometry.cell_forces``. Each cell's strain follows from its
**true** modulus and area (Eq A.1 inverted, eps = F / (E A)), and its bridge ratio from
``rigdaq.loadcell.bridge.ratio_from_strain`` (full Poisson bridge: Vo/Vex = GF eps (1 + nu) / 2).
The amplifier then sees that ratio plus the cell's zero offset and white noise.

The default application points are the thesis's calculated points of load case 1 (vertical):
front [-0.0057, -0.00108, 0.085] m (Table A.8), rear [-0.00465, 0.00327, 0.085] m (Table A.9).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.config.truth import BridgeTruth, SixAxisTruth
from rigdaq.loadcell.bridge import BridgeType, ratio_from_strain
from rigdaq.loadcell.sixaxis import SixAxisGeometry


@dataclass(frozen=True)
class SixClcReading:
    """One block of a simulated 6clc, all (n, 6) in cell order X1, X2, Y, Z1, Z2, Z3.

    ``cell_forces`` [N] and ``loads`` (Fx, Fy, Fz, Mx, My, Mz at the cv, Eq A.5) are the truth;
    ``ratios`` [V/V] what the amplifier digitises (offset and noise included), ``overload``
    where |ratio| exceeds the bridge's overload level.
    """

    cell_forces: NDArray[np.float64]
    loads: NDArray[np.float64]
    ratios: NDArray[np.float64]
    overload: NDArray[np.bool_]

    @classmethod
    def concatenate(cls, readings: Sequence[SixClcReading]) -> SixClcReading:
        """Join readings in order."""
        return cls(*(np.concatenate([getattr(r, f.name) for r in readings]) for f in fields(cls)))


class SixClcSim:
    """One simulated 6clc with its six bridges.

    Parameters
    ----------
    truth : SixAxisTruth
        Geometry, application point and the six cells' true moduli, areas and zero offsets.
    bridge : BridgeTruth
        Bridge type, gauge factor, Poisson ratio, noise and overload level.
    rng : numpy.random.Generator
        Source of the bridge noise (seeded by the rig for reproducible runs).
    """

    def __init__(self, truth: SixAxisTruth, bridge: BridgeTruth, rng: np.random.Generator) -> None:
        self.truth = truth
        self.bridge = bridge
        self.rng = rng
        self.geometry = SixAxisGeometry.symmetric(truth.d1, truth.d2, truth.d3)
        self.point = np.asarray(truth.point, dtype=np.float64)
        self.stiffness = np.array([c.stiffness for c in truth.cells])
        self.zero_offset = np.array([c.zero_offset for c in truth.cells])

    def cell_forces(self, force: ArrayLike) -> NDArray[np.float64]:
        """Eq A.6: the six cell forces (n, 6) [N] for applied forces (n, 3) [N] at the point."""
        return self.geometry.cell_forces(np.atleast_2d(force), self.point)

    def clean_ratios(self, cell_forces: ArrayLike) -> NDArray[np.float64]:
        """Noise-free bridge ratios [V/V] of cell forces, zero offsets included."""
        strain = np.asarray(cell_forces, dtype=np.float64) / self.stiffness
        b = self.bridge
        ratio = ratio_from_strain(
            strain, b.gauge_factor, b.poisson, bridge=cast("BridgeType", b.type)
        )
        return ratio + self.zero_offset

    def read(self, force: ArrayLike) -> SixClcReading:
        """Simulate a block of applied forces (n, 3): truth, noisy ratios and overload flags."""
        cells = self.cell_forces(force)
        ratios = self.clean_ratios(cells)
        if self.bridge.noise > 0:
            ratios = ratios + self.rng.normal(0.0, self.bridge.noise, ratios.shape)
        return SixClcReading(
            cell_forces=cells,
            loads=self.geometry.equivalent_loads(cells),
            ratios=ratios,
            overload=np.abs(ratios) > self.bridge.overload,
        )
