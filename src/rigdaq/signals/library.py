"""Signals by name from a signal library: ``make_signal`` and ``displacement_signal``."""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import SignalError
from rigdaq.signals.default_library import DEFAULT_LIBRARY
from rigdaq.signals.definitions import SignalLibrary, parse_library

__all__ = ["default_library", "displacement_signal", "make_signal"]


@cache
def default_library() -> SignalLibrary:
    """The validated built-in library (:data:`DEFAULT_LIBRARY`, equal to rigs/signals.yaml)."""
    return parse_library(DEFAULT_LIBRARY, "<built-in signal library>")


def make_signal(
    name: str,
    sample_rate: float,
    library: SignalLibrary | Mapping[str, Any] | None = None,
    seed: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Generate the signal ``name`` of a library.

    Parameters
    ----------
    name : str
        Signal name: "1".."5", "1m", "sine-0.05", "sine-0.5", "sweep", "shakedown",
        "calibration" in the built-in library.
    sample_rate : float
        Samples per second [Hz].
    library : SignalLibrary or mapping, optional
        A parsed library or the plain dict of a library file; the built-in one by default.
    seed : int, optional
        Overrides the library's seed of a random signal; unused by the other kinds.

    Returns
    -------
    t, y : ndarray
        Sample times from 0 [s] and values [m] or [N] (the definition's ``quantity``),
        starting and ending at rest.

    Examples
    --------
    >>> t, x = make_signal("1", 20.0)
    >>> float(x[0]), float(x[-1]), round(float(x.max()), 4)
    (0.0, 0.0, 0.002)
    """
    return _library(library).get(name).generate(sample_rate, seed)


def displacement_signal(
    number: int, sample_rate: float, seed: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Input displacement signal 1..5 of Kat (2012) (digest section 3) from the built-in library.

    Parameters
    ----------
    number : int
        1 to 5. (Modified signal 1 is ``make_signal("1m", ...)``.)
    sample_rate : float
        Samples per second [Hz].
    seed : int
        Seed of the random signals 3, 4 and 5 (the library's default is 0).

    Returns
    -------
    t, x : ndarray
        Sample times [s] and displacement [m], compression negative.
    """
    if isinstance(number, bool) or number not in (1, 2, 3, 4, 5):
        raise SignalError(f"displacement signals are numbered 1 to 5, got {number!r}")
    return make_signal(str(number), sample_rate, seed=seed)


def _library(library: SignalLibrary | Mapping[str, Any] | None) -> SignalLibrary:
    if library is None:
        return default_library()
    if isinstance(library, SignalLibrary):
        return library
    return parse_library(library)
