"""Elasto-plastic leaf spring (EPLS) models: elastic-linear, elastic-nonlinear and smooth.

Kat (2012) Ch 3 section 2 models a multi-leaf spring like an elasto-plastic material: after each
reversal the blades stick (solid beam, stiffness ``k``), then slip onto a layered line through
the origin, ``F = kL x`` while loading (|F| increasing) and ``F = kUL x`` while unloading.

Conventions: SI units (m, N, N/m); compression negative for both x and F; every stiffness is a
positive number, ``k > kL >= kUL > 0`` (so ``F = kL x`` with x < 0 gives F < 0).

Initial state: a model starts virgin at x = 0, F = 0 and reaches the first sample along the
loading line, so ``force(x)[0] == kL * x[0]``. A :class:`Stepper` advances one sample at a time
with exactly the result of :meth:`ElasticLinear.force` on the whole history.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.analysis import _kernels
from rigdaq.errors import ConfigError, SignalError

__all__ = [
    "MODELS",
    "EPLSModel",
    "ElasticLinear",
    "ElasticNonlinear",
    "SmoothEPLS",
    "Stepper",
    "layered_bounds",
]

FloatArray = NDArray[np.float64]


class EPLSModel(Protocol):
    """What every EPLS formulation offers."""

    k: float
    kL: float
    kUL: float

    def force(self, x: ArrayLike) -> FloatArray:
        """Force history [N] for a displacement history [m]."""
        ...

    def stepper(self) -> "Stepper":
        """A stateful object that advances the model one sample at a time."""
        ...


def _check_stiffness(owner: str, k: float, kL: float, kUL: float) -> None:
    """Refuse stiffnesses outside k > kL >= kUL > 0 (Kat (2012): |kL| > |kUL|, k steeper)."""
    values = {"k": k, "kL": kL, "kUL": kUL}
    for name, value in values.items():
        if not np.isfinite(value) or value <= 0.0:
            raise ConfigError(owner, name, value, "a finite positive stiffness [N/m]")
    if not k > kL:
        raise ConfigError(owner, "k", k, f"k > kL = {kL!r} (the solid beam is the stiffest)")
    if not kL >= kUL:
        raise ConfigError(owner, "kUL", kUL, f"kUL <= kL = {kL!r}")


def _as_history(x: ArrayLike) -> FloatArray:
    """A contiguous float64 1-D displacement history, refusing NaN and Inf."""
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.ndim != 1:
        raise SignalError(f"displacement history must be 1-D, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise SignalError("displacement history contains NaN or Inf")
    return arr


def layered_bounds(x: ArrayLike, kL: float, kUL: float) -> tuple[FloatArray, FloatArray]:
    """Lower and upper layered lines ``min/max(kL x, kUL x)`` that bound every EPLS force.

    Parameters
    ----------
    x : array_like
        Displacement [m].
    kL, kUL : float
        Layered loading and unloading stiffness [N/m].

    Returns
    -------
    lower, upper : ndarray
        The band the force lies in; both are zero at x = 0.
    """
    xa = np.asarray(x, dtype=np.float64)
    a, b = kL * xa, kUL * xa
    return np.minimum(a, b), np.maximum(a, b)


class Stepper:
    """Advances one EPLS model sample by sample (for real-time simulation).

    Parameters
    ----------
    model : EPLSModel
        The model to advance; it starts in the virgin state (x = 0, F = 0).

    Notes
    -----
    The state is the last sample, the direction of motion and the turning point of the current
    branch (see :mod:`rigdaq.analysis._kernels`); :meth:`step` and :meth:`advance` run the same
    compiled kernel as ``model.force``, so any split of a history gives the same forces.
    """

    def __init__(self, model: "ElasticLinear | ElasticNonlinear | SmoothEPLS") -> None:
        self.model = model
        self._state = np.zeros(_kernels.STATE_SIZE)
        self._one = np.zeros(1)
        self._out = np.zeros(1)

    @property
    def state(self) -> FloatArray:
        """A copy of the state ``[x_last, F_last, direction, x_branch, F_branch]``."""
        return self._state.copy()

    def step(self, x: float) -> float:
        """Move to displacement x [m] and return the force [N]."""
        if not np.isfinite(x):
            raise SignalError(f"displacement {x!r} is not finite")
        self._one[0] = x
        self.model._run(self._one, self._state, self._out)
        return float(self._out[0])

    def advance(self, x: ArrayLike) -> FloatArray:
        """Move through a chunk of displacements and return their forces."""
        arr = _as_history(x)
        out = np.empty_like(arr)
        self.model._run(arr, self._state, out)
        return out


class _Base(ABC):
    """Shared driver: validated history in, compiled kernel, force out."""

    @abstractmethod
    def _run(self, x: FloatArray, state: FloatArray, out: FloatArray) -> None:
        """Advance ``state`` through ``x``, writing the forces into ``out``."""

    def force(self, x: ArrayLike) -> FloatArray:
        """Force history [N] for a displacement history x [m], from the virgin state.

        Parameters
        ----------
        x : array_like
            1-D displacement history [m], compression negative.

        Returns
        -------
        ndarray
            Force [N] at every sample.
        """
        arr = _as_history(x)
        out = np.empty_like(arr)
        self._run(arr, np.zeros(_kernels.STATE_SIZE), out)
        return out

    def stepper(self) -> Stepper:
        """A :class:`Stepper` in the virgin state."""
        return Stepper(self)  # type: ignore[arg-type]


@dataclass(frozen=True)
class ElasticLinear(_Base):
    """Elastic-linear EPLS, Kat (2012) Table 3.1 (three parameters).

    Parameters
    ----------
    k : float
        Solid-beam stiffness [N/m], followed from every turning point.
    kL : float
        Layered loading stiffness [N/m] (line F = kL x, |F| increasing).
    kUL : float
        Layered unloading stiffness [N/m] (line F = kUL x), ``k > kL >= kUL > 0``.

    Notes
    -----
    From a turning point (x_tp, F_tp) the force follows F = F_tp + k (x - x_tp) until it meets
    the layered line of the new direction, then that line; the meeting force is the
    elastic-linear frictional yield force. Because both layered lines pass through the origin
    and k is steeper than both, this is a play operator: for motion in direction d the force is
    ``min(F_tp + k (x - x_tp), max(kL x, kUL x))`` (d > 0) or ``max(..., min(kL x, kUL x))``
    (d < 0), exact for any sampling.

    Examples
    --------
    >>> ElasticLinear(4e6, 1.5e6, 1.2e6).force([-0.01, -0.009]).round(1).tolist()
    [-15000.0, -11000.0]
    """

    k: float
    kL: float
    kUL: float

    def __post_init__(self) -> None:
        _check_stiffness(type(self).__name__, self.k, self.kL, self.kUL)

    def _run(self, x: FloatArray, state: FloatArray, out: FloatArray) -> None:
        _kernels._linear_run(x, self.k, self.kL, self.kUL, state, out)


@dataclass(frozen=True)
class ElasticNonlinear(_Base):
    """Elastic-nonlinear EPLS, Kat (2012) Table 3.3 (four parameters).

    Parameters
    ----------
    k, kL, kUL : float
        Solid-beam, layered loading and layered unloading stiffness [N/m],
        ``k > kL >= kUL > 0``.
    fy : float
        Yield fraction fy,UL of Eq 3.4, ``0 < fy <= 1`` (Table 3.2 measured 0.869 and 0.889).

    Notes
    -----
    From a turning point (x_tp, F_tp) the force follows slope k up to the frictional yield
    force: Fy = fy F_tp on an unloading branch (Eq 3.4) and Fy = F_tp / fy on a loading branch.
    **Decision** (digest section 4, the thesis does not print its delta-k law): from the yield
    point (xy, Fy) the tangent stiffness falls linearly from k to the layered slope ke, a
    quadratic fillet meeting the layered line tangentially:

    .. math:: u_e = 2 (F_y - k_e x_y) / (k_e - k), \\quad
              F = F_y + k u + (k_e - k) u^2 / (2 u_e), \\quad u = x - x_y \\in [0, u_e]

    so F - ke x = (Fy - ke xy)(1 - u/ue)^2 never crosses the line. If the solid line meets the
    layered line before Fy, the branch is elastic-linear (sharp corner). Project decision beyond
    the digest: when an unloading fillet would pass x = 0 (where both layered lines meet), it
    ends at the origin instead, with ke replaced by ``2 Fy / xy - k`` (the only quadratic with
    the same start and initial slope through the origin); past the origin the force follows the
    loading line of the other side, as in the elastic-linear model. Loading and unloading are
    told apart by |F|, so the model is odd-symmetric: compression and extension alike.

    Examples
    --------
    >>> m = ElasticNonlinear(4e6, 1.5e6, 1.2e6, 0.87)
    >>> m.force([-0.03, -0.0299]).round(1).tolist()
    [-45000.0, -44600.0]
    """

    k: float
    kL: float
    kUL: float
    fy: float

    def __post_init__(self) -> None:
        _check_stiffness(type(self).__name__, self.k, self.kL, self.kUL)
        if not 0.0 < self.fy <= 1.0:
            raise ConfigError(type(self).__name__, "fy", self.fy, "a yield fraction in (0, 1]")

    def _run(self, x: FloatArray, state: FloatArray, out: FloatArray) -> None:
        _kernels._nonlinear_run(x, self.k, self.kL, self.kUL, self.fy, state, out)


@dataclass(frozen=True)
class SmoothEPLS(_Base):
    """Smooth EPLS: the Ramberg-Osgood-type formulation Kat (2012) Ch 6 recommends.

    Parameters
    ----------
    k, kL, kUL : float
        Solid-beam, layered loading and layered unloading stiffness [N/m],
        ``k > kL >= kUL > 0``.
    n : float, default 4.0
        Sharpness of the transition (n -> infinity gives the elastic-linear corner). The default
        is fixed, so the model needs only k, kL and kUL: n = 4 matched elastic-nonlinear data
        with the Table 3.2 yield fraction best among 1..6 (docs/analysis-epls.md). n = 2 and 4
        run by square roots; other values call pow and run about 7 times slower.

    Notes
    -----
    A Menegotto-Pinto curve (an explicit relative of Ramberg-Osgood) with the two asymptotes of
    the elastic-linear branch: the solid line through the turning point and the layered line
    F = ke x. With s = d (x - x_tp) the distance moved, s_c the distance to the elastic-linear
    corner and delta_0 = (k - ke) s_c the initial gap to the layered line,

    .. math:: F = k_e x - d\\, \\delta_0 \\left(1 - \\frac{s / s_c}
              {(1 + (s / s_c)^n)^{1/n}}\\right)

    starts with slope k and approaches the layered line smoothly. The force is clipped to the
    band between the layered lines (it only matters within a fraction of a percent of x = 0
    on unloading branches, where the band closes), and past x = 0 it follows the loading line
    of the other side. Closed form per branch, so it is rate-independent like the others.

    Examples
    --------
    >>> SmoothEPLS(4e6, 1.5e6, 1.2e6).force([-0.01]).round(1).tolist()
    [-15000.0]
    """

    k: float
    kL: float
    kUL: float
    n: float = 4.0

    def __post_init__(self) -> None:
        _check_stiffness(type(self).__name__, self.k, self.kL, self.kUL)
        if not (np.isfinite(self.n) and self.n >= 0.5):
            raise ConfigError(type(self).__name__, "n", self.n, "a finite sharpness >= 0.5")

    def _run(self, x: FloatArray, state: FloatArray, out: FloatArray) -> None:
        _kernels._smooth_run(x, self.k, self.kL, self.kUL, self.n, state, out)


MODELS: dict[str, type[ElasticLinear] | type[ElasticNonlinear] | type[SmoothEPLS]] = {
    "elastic-linear": ElasticLinear,
    "elastic-nonlinear": ElasticNonlinear,
    "smooth": SmoothEPLS,
}
