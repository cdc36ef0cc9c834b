"""The procedure's measurements and refusals: strain, provisional stiffness, zero return,
disconnected and reversed cells, a saturating reference (Kat 2012, App. A.1)."""

from __future__ import annotations

from typing import cast

import numpy as np
from numpy.typing import NDArray

from rigdaq.calibrate.phases import PhaseData
from rigdaq.config.rig import Amplifier
from rigdaq.errors import CalibrationError
from rigdaq.loadcell.bridge import BridgeType, strain_from_ratio
from rigdaq.loadcell.uniaxial import zero_return_offsets

#: |correlation| of cell strain with the reference force below which a cell is not in the chain.
MIN_CORRELATION = 0.9


def strain(data: PhaseData, amplifier: Amplifier, tare_ratio: float) -> NDArray[np.float64]:
    """Cell strain [-] from its bridge ratio, zeroed at the tare (full bridge, Eq A.1)."""
    out: NDArray[np.float64] = strain_from_ratio(
        data.ratio - tare_ratio,
        amplifier.gauge_factor,
        amplifier.poisson,
        bridge=cast("BridgeType", amplifier.bridge),
    )
    return out


def check_reference(data: PhaseData, full_scale: float) -> None:
    """Refuse a phase in which the reference cell overloaded or reached its full scale."""
    hit = data.overload | (np.abs(data.reference) >= 0.999 * full_scale)
    if np.any(hit):
        peak = float(np.max(np.abs(data.reference)))
        raise CalibrationError(
            f"the reference cell saturates in phase {data.phase.name} (|F| reached {peak:.0f} N, "
            f"full scale {full_scale:.0f} N, {int(hit.sum())} samples): use a larger reference "
            "cell or a smaller load history"
        )


def provisional_stiffness(
    eps: NDArray[np.float64], reference: NDArray[np.float64], unloaded_below: float, cell: str
) -> float:
    """E A [N] by least squares over the loaded samples; refuses a flat or reversed cell."""
    loaded = np.abs(reference) >= unloaded_below
    e, r = eps[loaded], reference[loaded]
    if e.size < 3 or np.ptp(r) < unloaded_below:
        raise CalibrationError(f"cell {cell}: the chain was not loaded (reference stayed near 0)")
    corr = float(np.corrcoef(e, r)[0, 1]) if np.std(e) > 0 else 0.0
    if not abs(corr) >= MIN_CORRELATION:
        raise CalibrationError(
            f"cell {cell} gives no signal that follows the reference (correlation {corr:.2f}): "
            "the cell is disconnected (flat output) or not in the load path; check its cable"
        )
    k = float(e @ r / (e @ e))
    if k < 0:
        raise CalibrationError(
            f"cell {cell}: negative E*A ({k:.4g} N): the bridge is wired with reversed polarity; "
            "swap its signal leads (or excitation) and calibrate again"
        )
    return k


def zero_offsets(
    eps: NDArray[np.float64],
    reference: NDArray[np.float64],
    stiffness: float,
    unloaded_below: float,
) -> NDArray[np.float64]:
    """Cell minus reference force [N] in each unloaded interval after a loaded one."""
    return zero_return_offsets(eps * stiffness, reference, unloaded_below)
