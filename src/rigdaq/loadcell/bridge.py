"""Wheatstone-bridge ratio to strain (and back) for the common gauge configurations; shunt checks.

Conventions: ``ratio`` is the bridge output Vo/Vex in V/V after subtracting the unstrained output,
positive for tension of the primary (axial) gauge; strain is positive in tension. The bridge types
carry National Instruments' names (quarter-I, quarter-II, half-I, half-II, full-I, full-II,
full-III); NI writes the same formulas with a leading minus because it defines Vr with the
opposite sign.

The default ``"full-poisson"`` is the thesis's uni-axial cell (Kat 2012, App. A.1): two 0/90
rosettes, axial gauges in opposite arms and Poisson gauges in the other two, whose first-order
output is Vo/Vex = GF eps (1 + nu) / 2, so eps = 2 (Vo/Vex) / (GF (1 + nu)). Its exact output is
nonlinear (``"full-III"``): GF eps (1 + nu) / (2 + GF eps (1 - nu)); the two differ by
r (1 - nu) / (1 + nu) relative, 0.16 % at 3 mV/V. rigdaq keeps the thesis form as the default so
fitted moduli stay comparable with Table A.3; a rig file may choose ``full-III``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

BridgeType = Literal[
    "full-poisson", "quarter-I", "quarter-II", "half-I", "half-II", "full-I", "full-II", "full-III"
]
BRIDGE_TYPES: tuple[str, ...] = (
    "full-poisson",
    "quarter-I",
    "quarter-II",
    "half-I",
    "half-II",
    "full-I",
    "full-II",
    "full-III",
)
_LEAD_TYPES = ("quarter-I", "quarter-II", "half-I", "half-II")


def _check(bridge: str, lead_resistance: float, gauge_resistance: float) -> float:
    if bridge not in BRIDGE_TYPES:
        raise ValueError(f"bridge {bridge!r} unknown; valid: {', '.join(BRIDGE_TYPES)}")
    if gauge_resistance <= 0:
        raise ValueError(f"gauge_resistance must be > 0 ohm, got {gauge_resistance}")
    if lead_resistance < 0:
        raise ValueError(f"lead_resistance must be >= 0 ohm, got {lead_resistance}")
    if lead_resistance and bridge not in _LEAD_TYPES:
        raise ValueError(
            f"lead-resistance correction applies to {', '.join(_LEAD_TYPES)}, not {bridge!r} "
            "(a remote-sensed full bridge has no lead error)"
        )
    return lead_resistance / gauge_resistance


def strain_from_ratio(
    ratio: ArrayLike,
    gauge_factor: float,
    poisson: float,
    *,
    bridge: BridgeType = "full-poisson",
    lead_resistance: float = 0.0,
    gauge_resistance: float = 350.0,
) -> NDArray[np.float64]:
    """Strain from a bridge ratio Vo/Vex.

    Parameters
    ----------
    ratio : array_like
        Bridge output Vo/Vex [V/V], unstrained output removed.
    gauge_factor, poisson : float
        Gauge factor GF and the Poisson ratio nu of the cell material.
    bridge : str
        Configuration (module docstring); default the thesis's full Poisson bridge.
    lead_resistance, gauge_resistance : float
        RL and Rg [ohm] for the three-wire quarter and half bridges.

    Notes
    -----
    With rho = RL / Rg (NI's formulas, exact for three-wire connections):

    - full-poisson: eps = 2 r / (GF (1 + nu))                   (Kat 2012, App. A.1)
    - quarter-I/II: eps = 4 r (1 + rho) / (GF (1 - 2 r))
    - half-I:       eps = 4 r (1 + rho) / (GF ((1 + nu) - 2 r (1 - nu)))
    - half-II:      eps = 2 r (1 + rho) / GF
    - full-I:       eps = r / GF
    - full-II:      eps = 2 r / (GF (1 + nu))
    - full-III:     eps = 2 r / (GF ((1 + nu) - r (1 - nu)))

    Examples
    --------
    >>> round(float(strain_from_ratio(1.3e-3, 2.0, 0.3)), 12)
    0.001
    """
    r = np.asarray(ratio, dtype=float)
    rho = _check(bridge, lead_resistance, gauge_resistance)
    gf, nu = float(gauge_factor), float(poisson)
    if bridge in ("full-poisson", "full-II"):
        return 2.0 * r / (gf * (1.0 + nu))
    if bridge in ("quarter-I", "quarter-II"):
        return 4.0 * r * (1.0 + rho) / (gf * (1.0 - 2.0 * r))
    if bridge == "half-I":
        return 4.0 * r * (1.0 + rho) / (gf * ((1.0 + nu) - 2.0 * r * (1.0 - nu)))
    if bridge == "half-II":
        return 2.0 * r * (1.0 + rho) / gf
    if bridge == "full-I":
        return r / gf
    return 2.0 * r / (gf * ((1.0 + nu) - r * (1.0 - nu)))


def ratio_from_strain(
    strain: ArrayLike,
    gauge_factor: float,
    poisson: float,
    *,
    bridge: BridgeType = "full-poisson",
    lead_resistance: float = 0.0,
    gauge_resistance: float = 350.0,
) -> NDArray[np.float64]:
    """Bridge ratio Vo/Vex for a strain: the exact inverse of :func:`strain_from_ratio`.

    The virtual rig's amplifiers use it, so a simulated bridge reads back exactly.
    """
    e = np.asarray(strain, dtype=float)
    rho = _check(bridge, lead_resistance, gauge_resistance)
    g = float(gauge_factor) * e
    nu = float(poisson)
    if bridge in ("full-poisson", "full-II"):
        return g * (1.0 + nu) / 2.0
    if bridge in ("quarter-I", "quarter-II"):
        x = g / (1.0 + rho)
        return x / (4.0 + 2.0 * x)
    if bridge == "half-I":
        x = g / (1.0 + rho)
        return x * (1.0 + nu) / (4.0 + 2.0 * x * (1.0 - nu))
    if bridge == "half-II":
        return g / (2.0 * (1.0 + rho))
    if bridge == "full-I":
        return g
    return g * (1.0 + nu) / (2.0 + g * (1.0 - nu))


def bridge_output(arm_changes: ArrayLike) -> NDArray[np.float64]:
    """Exact Wheatstone output Vo/Vex for relative resistance changes of the four arms.

    ``arm_changes[..., i]`` is dR/R of arm i+1; arms 1 and 3 are opposite (their changes add),
    arms 1 and 2 adjacent (theirs subtract): Vo/Vex = R1/(R1+R2) - R4/(R3+R4).
    """
    x = np.asarray(arm_changes, dtype=float)
    x1, x2, x3, x4 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    return (1.0 + x1) / (2.0 + x1 + x2) - (1.0 + x4) / (2.0 + x3 + x4)


def shunt_ratio(gauge_resistance: float, shunt_resistance: float) -> float:
    """Exact bridge ratio produced by a shunt resistor across one arm of an equal-arm bridge.

    The shunted arm becomes Rg Rs / (Rg + Rs), a relative change x = -Rg / (Rg + Rs), so
    Vo/Vex = x / (2 (2 + x)) = -Rg / (2 (Rg + 2 Rs)). The usual approximation is -Rg / (4 Rs)
    (:func:`shunt_ratio_approx`); they differ by a factor 1 + Rg / (2 Rs).
    """
    if gauge_resistance <= 0 or shunt_resistance <= 0:
        raise ValueError("gauge and shunt resistances must be > 0 ohm")
    return -gauge_resistance / (2.0 * (gauge_resistance + 2.0 * shunt_resistance))


def shunt_ratio_approx(gauge_resistance: float, shunt_resistance: float) -> float:
    """First-order shunt-calibration ratio -Rg / (4 Rs)."""
    if gauge_resistance <= 0 or shunt_resistance <= 0:
        raise ValueError("gauge and shunt resistances must be > 0 ohm")
    return -gauge_resistance / (4.0 * shunt_resistance)


def shunt_check(
    measured_ratio: float,
    gauge_resistance: float,
    shunt_resistance: float,
    tolerance: float = 0.005,
) -> tuple[bool, float]:
    """Compare a measured shunt step with the exact expectation.

    Returns ``(ok, relative_error)`` where ``relative_error = measured / expected - 1`` and
    ``ok`` is ``abs(relative_error) <= tolerance``.
    """
    expected = shunt_ratio(gauge_resistance, shunt_resistance)
    rel = float(measured_ratio) / expected - 1.0
    return abs(rel) <= tolerance, rel
