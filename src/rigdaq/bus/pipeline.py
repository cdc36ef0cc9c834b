"""Block conversion of aligned samples: bridge ratio -> strain -> cell force -> 6clc loads.

The chain of Kat (2012), App. A, computed by the pure :mod:`rigdaq.loadcell.chain` (each
cell's strain from its bridge ratio, its force by Eq A.1, each six-component load cell's
equivalent loads by Eq A.5), then the hanger forces and the load cells' spring force by
:mod:`rigdaq.analysis.suspension`; the actuator's displacement and force pass through. A tare
step zeroes the cells under the rig's own mass, as the thesis did; the un-zeroed ratios and
forces are always kept beside the tared values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.analysis.suspension import loadcell_spring_force, measured_hangers
from rigdaq.bus.align import SampleBlock
from rigdaq.errors import CalibrationError, ConfigError
from rigdaq.loadcell.bridge import BridgeType
from rigdaq.loadcell.chain import QUANTITIES, cell_chain, equivalent_loads
from rigdaq.loadcell.sixaxis import SixAxisGeometry
from rigdaq.loadcell.units import CellInput

if TYPE_CHECKING:
    from rigdaq.config.rig import Rig

__all__ = [
    "ConvertedBlock",
    "Converter",
    "SixAxisSpec",
    "converter_for",
]

_Six = tuple[str, str, str, str, str, str]

Samples = SampleBlock | Mapping[str, ArrayLike]


@dataclass(frozen=True)
class SixAxisSpec:
    """One six-component load cell: its name, geometry (or 6x6 matrix A of Eq A.6) and the
    names of its six cells in the order X1, X2, Y, Z1, Z2, Z3."""

    name: str
    geometry: SixAxisGeometry | NDArray[np.float64]
    cells: tuple[str, str, str, str, str, str]

    @property
    def matrix(self) -> NDArray[np.float64]:
        """A of Eq A.6."""
        if isinstance(self.geometry, SixAxisGeometry):
            return self.geometry.matrix
        a = np.asarray(self.geometry, dtype=float)
        if a.shape != (6, 6):
            raise ConfigError("rig", f"{self.name}.matrix", a.shape, "a 6x6 matrix")
        return a


@dataclass(frozen=True)
class ConvertedBlock:
    """Converted samples; rows match the input samples.

    ``ratio``, ``strain``, ``force_raw`` (un-zeroed) and ``force`` (tared) are (n, cells) in
    the order of ``cells``; ``loads`` / ``loads_raw`` map each 6clc to (n, 6) Fx, Fy, Fz, Mx,
    My, Mz [N, N.m] from the tared / un-zeroed cell forces; ``displacement`` [m] and
    ``actuator_force`` [N] come from the actuator (NaN where not configured); ``hangers``
    (n, 4) FxF, FzF, FxR, FzR and ``loadcell_spring_force`` (n,) -(FzF + FzR) [N] from the
    first two 6clcs' tared loads (front, rear; NaN with fewer 6clcs).
    """

    cells: tuple[str, ...]
    sample: NDArray[np.int64] | None
    ratio: NDArray[np.float64]
    strain: NDArray[np.float64]
    force_raw: NDArray[np.float64]
    force: NDArray[np.float64]
    loads: dict[str, NDArray[np.float64]]
    loads_raw: dict[str, NDArray[np.float64]]
    displacement: NDArray[np.float64]
    actuator_force: NDArray[np.float64]
    hangers: NDArray[np.float64]
    loadcell_spring_force: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.ratio.shape[0])

    def cell(self, name: str) -> NDArray[np.float64]:
        """Tared force [N] of cell ``name``."""
        return self.force[:, self.cells.index(name)]

    @classmethod
    def concatenate(cls, blocks: Sequence[ConvertedBlock]) -> ConvertedBlock:
        """Consecutive blocks (of one converter) as one, their rows in order."""
        if len(blocks) == 1:
            return blocks[0]
        first = blocks[0]

        def cat(name: str) -> NDArray[np.float64]:
            return np.concatenate([getattr(b, name) for b in blocks])

        samples = [b.sample for b in blocks if b.sample is not None]
        return cls(
            cells=first.cells,
            sample=np.concatenate(samples) if len(samples) == len(blocks) else None,
            ratio=cat("ratio"),
            strain=cat("strain"),
            force_raw=cat("force_raw"),
            force=cat("force"),
            loads={k: np.concatenate([b.loads[k] for b in blocks]) for k in first.loads},
            loads_raw={k: np.concatenate([b.loads_raw[k] for b in blocks]) for k in first.loads},
            displacement=cat("displacement"),
            actuator_force=cat("actuator_force"),
            hangers=cat("hangers"),
            loadcell_spring_force=cat("loadcell_spring_force"),
        )


def _per_cell(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    a = np.broadcast_to(np.asarray(value, dtype=float), (n,))
    if not np.all(np.isfinite(a)) or (name != "poisson" and np.any(a <= 0)):
        raise CalibrationError(
            f"{name} must be finite{'' if name == 'poisson' else ' and > 0'}, got {a}"
        )
    return a.copy()


class Converter:
    """Convert aligned samples into cell forces and six-component loads, block by block.

    Parameters
    ----------
    cells : sequence of str
        Channel names of the cells (bridge ratio [V/V] columns of the samples).
    gauge_factor, poisson, youngs_modulus, area : array_like
        Per cell (or one value for all): GF, nu, E [Pa], A [m^2] (App. A.1, Tables A.1, A.3).
    six_axis : sequence of SixAxisSpec
        The 6clcs; their cells must be among ``cells``.
    displacement, actuator_force : str or None
        Channel names of the actuator's displacement [m] and force [N].
    bridge : str
        Bridge type (:func:`rigdaq.loadcell.bridge.strain_from_ratio`), default full Poisson.
    inputs : sequence of CellInput, optional
        Per cell, what its channel measures (default: every cell a bridge ratio in V/V).

    Notes
    -----
    :func:`rigdaq.loadcell.chain.cell_chain`: eps = 2 r / (GF (1 + nu)) (App. A.1);
    F = eps E A (Eq A.1); :func:`~rigdaq.loadcell.chain.equivalent_loads`: loads = A x
    (Eq A.5) with x the six tared cell forces X1, X2, Y, Z1, Z2, Z3. A cell measured as a
    strain enters at eps (its ratio is NaN); a cell measured as a force (a force-output
    amplifier) enters at F, its strain being F / (E A) and its ratio NaN. Tare:
    F_tared = F - F_0 where F_0 is the mean un-zeroed force over the tare samples (the rig at
    rest under its own mass).
    """

    def __init__(
        self,
        cells: Sequence[str],
        gauge_factor: ArrayLike,
        poisson: ArrayLike,
        youngs_modulus: ArrayLike,
        area: ArrayLike,
        six_axis: Sequence[SixAxisSpec] = (),
        *,
        displacement: str | None = "displacement",
        actuator_force: str | None = "actuator_force",
        bridge: BridgeType = "full-poisson",
        inputs: Sequence[CellInput] | None = None,
    ) -> None:
        self.cells = tuple(cells)
        n = len(self.cells)
        self.inputs = tuple(inputs) if inputs is not None else (CellInput(),) * n
        if len(self.inputs) != n or any(i.quantity not in QUANTITIES for i in self.inputs):
            raise ConfigError("rig", "cells", self.inputs, f"{n} inputs of {QUANTITIES}")
        self._gain = np.array([i.gain for i in self.inputs])
        self._offset = np.array([i.offset for i in self.inputs])
        self._quantity = tuple(i.quantity for i in self.inputs)
        self._scaled = bool(np.any(self._gain != 1) or self._offset.any())
        self.gauge_factor = _per_cell("gauge_factor", gauge_factor, n)
        self.poisson = _per_cell("poisson", poisson, n)
        self.youngs_modulus = _per_cell("youngs_modulus", youngs_modulus, n)
        self.area = _per_cell("area", area, n)
        self.bridge: BridgeType = bridge
        self.six_axis = tuple(six_axis)
        self._six_index = {s.name: self._cell_index(s) for s in self.six_axis}
        self._matrices = {s.name: s.matrix for s in self.six_axis}
        self.displacement, self.actuator_force = displacement, actuator_force
        self.tare_offsets = np.zeros(n)

    def _cell_index(self, spec: SixAxisSpec) -> NDArray[np.intp]:
        missing = [c for c in spec.cells if c not in self.cells]
        if len(spec.cells) != 6 or missing:
            raise ConfigError("rig", f"{spec.name}.cells", spec.cells, f"six of {self.cells}")
        return np.array([self.cells.index(c) for c in spec.cells])

    def _ratios(self, samples: Samples) -> NDArray[np.float64]:
        cols = samples.values if isinstance(samples, SampleBlock) else samples
        return np.column_stack([np.asarray(cols[c], dtype=float) for c in self.cells])

    def forces(self, samples: Samples) -> tuple[NDArray, NDArray, NDArray]:
        """Ratios, strains and un-zeroed cell forces, each (n, cells).

        A cell measured as a strain or a force has NaN ratios (and, for a force, the strain
        F / (E A)).
        """
        si = self._ratios(samples)
        if self._scaled:
            si = si * self._gain + self._offset
        c = cell_chain(
            si,
            self.gauge_factor,
            self.poisson,
            self.youngs_modulus,
            self.area,
            quantity=self._quantity,
            bridge=self.bridge,
        )
        return c.ratio, c.strain, c.force

    def tare(self, samples: Samples) -> NDArray[np.float64]:
        """Zero the cells: offsets = mean un-zeroed force per cell over ``samples`` [N].

        Incomplete (NaN) samples are ignored. Raises CalibrationError if a cell has none.
        """
        _, _, f = self.forces(samples)
        ok = np.isfinite(f)
        if not ok.any(axis=0).all():
            bad = [c for c, k in zip(self.cells, ok.any(axis=0), strict=True) if not k]
            raise CalibrationError(f"tare: no valid samples for cells {bad}")
        self.tare_offsets = np.nanmean(f, axis=0)
        return self.tare_offsets.copy()

    def clear_tare(self) -> None:
        """Forget the tare (offsets back to zero)."""
        self.tare_offsets = np.zeros(len(self.cells))

    def _loads(self, f: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        return {n: equivalent_loads(f[:, i], self._matrices[n]) for n, i in self._six_index.items()}

    def _hangers(self, loads: Mapping[str, NDArray[np.float64]], n: int) -> tuple[NDArray, NDArray]:
        if len(self.six_axis) < 2:
            return np.full((n, 4), np.nan), np.full(n, np.nan)
        front, rear = (loads[s.name] for s in self.six_axis[:2])
        return measured_hangers(front, rear), loadcell_spring_force(front, rear)

    def _column(self, samples: Samples, name: str | None, n: int) -> NDArray[np.float64]:
        cols = samples.values if isinstance(samples, SampleBlock) else samples
        if name is None:
            return np.full(n, np.nan)
        return np.asarray(cols[name], dtype=float)

    def convert(self, samples: Samples) -> ConvertedBlock:
        """Convert one block of samples (a SampleBlock or a mapping column -> array)."""
        r, strain, raw = self.forces(samples)
        tared = raw - self.tare_offsets
        loads = self._loads(tared)
        hangers, spring = self._hangers(loads, r.shape[0])
        return ConvertedBlock(
            cells=self.cells,
            sample=samples.sample if isinstance(samples, SampleBlock) else None,
            ratio=r,
            strain=strain,
            force_raw=raw,
            force=tared,
            loads=loads,
            loads_raw=self._loads(raw),
            displacement=self._column(samples, self.displacement, r.shape[0]),
            actuator_force=self._column(samples, self.actuator_force, r.shape[0]),
            hangers=hangers,
            loadcell_spring_force=spring,
        )


def converter_for(rig: Rig) -> Converter:
    """The conversion of a rig file: its cells, amplifier, calibrations and 6clcs (each with
    its fitted matrix where the rig file names one, else the geometric Eq A.5 matrix)."""
    cells = rig.cells
    cal = [rig.calibrations[c] for c in cells]
    missing = [c.cell for c in cal if c.youngs_modulus is None]
    if missing:
        raise CalibrationError(f"cells without a Young's modulus: {missing}")
    channels = {c.name for c in rig.can.channels}
    return Converter(
        cells,
        rig.amplifier.gauge_factor,
        rig.amplifier.poisson,
        [float(c.youngs_modulus or 0.0) for c in cal],
        [c.area for c in cal],
        [
            SixAxisSpec(lc.name, lc.measurement_matrix, cast("_Six", lc.cells))
            for lc in rig.loadcells
        ],
        displacement="displacement" if "displacement" in channels else None,
        actuator_force="actuator_force" if "actuator_force" in channels else None,
        bridge=cast("BridgeType", rig.amplifier.bridge),
        inputs=[rig.can.channel(c).input for c in cells],
    )
