"""What a cell's channel measures: the cell units and the input record of a cell channel.

A cell's decoded value is a bridge ratio, a strain or a force, in the unit of its DBC signal (or
of a two-point scale of amplifier digits); :class:`CellInput` says which and how it becomes SI,
before :mod:`rigdaq.loadcell.chain` turns it into the cell's force (Eq A.1).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ["CELL_UNITS", "CellInput", "cell_input"]

#: Units a cell channel may have (its DBC signal's unit, or a two-point scale's): the quantity
#: and the factor to its SI unit (V/V for a bridge ratio, m/m for a strain, N for a force).
CELL_UNITS: Mapping[str, tuple[str, float]] = {
    "V/V": ("ratio", 1.0),
    "mV/V": ("ratio", 1e-3),
    "uV/V": ("ratio", 1e-6),
    "\u00b5V/V": ("ratio", 1e-6),
    "m/m": ("strain", 1.0),
    "um/m": ("strain", 1e-6),
    "\u00b5m/m": ("strain", 1e-6),
    "ue": ("strain", 1e-6),
    "\u00b5e": ("strain", 1e-6),
    "N": ("force", 1.0),
    "kN": ("force", 1e3),
}


@dataclass(frozen=True)
class CellInput:
    """What a cell's channel measures and how its decoded value becomes SI.

    ``quantity`` is ``ratio`` (bridge output Vo/Vex [V/V]), ``strain`` [m/m] or ``force`` [N];
    SI value = ``gain`` * decoded value + ``offset`` (the unit's factor, or a two-point scale
    of amplifier digits).
    """

    quantity: str = "ratio"
    gain: float = 1.0
    offset: float = 0.0


def cell_input(unit: str) -> CellInput:
    """The input of a cell channel whose values carry ``unit`` (KeyError if not a cell unit).

    Examples
    --------
    >>> cell_input("mV/V")
    CellInput(quantity='ratio', gain=0.001, offset=0.0)
    """
    quantity, factor = CELL_UNITS[unit]
    return CellInput(quantity, factor)
