"""Spring plants that are not the EPLS: a Bouc-Wen spring and a multi-leaf stick-slip stack.

The virtual rig's default spring is an EPLS (:mod:`rigdaq.sim.plant`), so an EPLS fit to its data
agrees with the truth almost exactly and says nothing about model error. These plants give the
virtual rig a truth of another kind (``rigs/sim/*.sim.yaml``, ``spring: model: bouc-wen`` or
``stick-slip``; ``docs/characterise.md``). Both are displacement-driven, rate-independent and
odd-symmetric, compression negative, with an explicit state so a history can be split anywhere.

**Bouc-Wen** (n = 1; Ismail, Ikhouane & Rodellar 2009):
``F = alpha k x + (1 - alpha) k z`` with ``dz = dx - beta |dx| z - gamma dx |z|``. On a monotone
step the equation is linear in z on each side of z = 0, so it is integrated in closed form
(exact for any sampling): ``dz/ds = 1 - c z`` with s the distance moved, ``c = beta + gamma``
while z has the sign of the motion and ``c = beta - gamma`` otherwise. z saturates at
``1 / (beta + gamma)``; ``beta = gamma = 0`` is a linear spring of stiffness k.

**Stick-slip stack**: the layered beam (the blades free to slide, stiffness ``k_layered`` from the
blade stack, Kat (2012) App. B) in parallel with one Jenkins element per blade interface
(a spring of stiffness ``(k_stick - k_layered) / interfaces`` in series with a Coulomb slider).
Interface i slips at ``w_i (preload + friction |k_layered x|)``: a constant part from the U-bolt
clamp and a part proportional to the load pressing the blades together, graded over the
interfaces with weights ``w_i = 2 i / (n (n + 1))`` (i = 1..n, sum 1) so the stack slips
progressively. Zero friction and preload give the layered beam alone (elastic); a slip force
that is never reached gives the stuck stack, elastic with stiffness ``k_stick``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import ConfigError, SignalError

__all__ = ["BoucWenSpring", "StickSlipSpring", "loop_energy"]

FloatArray = NDArray[np.float64]


@njit(cache=True, inline="always")
def _bw_advance(z: float, s: float, beta: float, gamma: float) -> float:
    """z after moving s >= 0 in the direction of +z (the caller mirrors for negative motion)."""
    if z < 0.0:
        c = beta - gamma
        to_zero = -z if c == 0.0 else math.log(1.0 - c * z) / c
        if s <= to_zero:
            return z + s if c == 0.0 else 1.0 / c + (z - 1.0 / c) * math.exp(-c * s)
        s -= to_zero
        z = 0.0
    c = beta + gamma
    if c == 0.0:
        return z + s
    return 1.0 / c + (z - 1.0 / c) * math.exp(-c * s)


@njit(cache=True)
def _bouc_wen_run(
    x: np.ndarray,
    k: float,
    alpha: float,
    beta: float,
    gamma: float,
    state: np.ndarray,
    out: np.ndarray,
) -> None:
    """Advance the Bouc-Wen state ``[x_last, z]`` through x, writing the forces."""
    xl, z = state[0], state[1]
    for i in range(x.shape[0]):
        dx = x[i] - xl
        if dx > 0.0:
            z = _bw_advance(z, dx, beta, gamma)
        elif dx < 0.0:
            z = -_bw_advance(-z, -dx, beta, gamma)
        xl = x[i]
        out[i] = alpha * k * xl + (1.0 - alpha) * k * z
    state[0], state[1] = xl, z


@njit(cache=True)
def _stick_slip_run(
    x: np.ndarray,
    k_layered: float,
    k_element: float,
    weights: np.ndarray,
    preload: float,
    friction: float,
    state: np.ndarray,
    out: np.ndarray,
) -> None:
    """Advance ``[x_last, z_1 .. z_n]`` (the interface forces) through x, writing the forces."""
    xl = state[0]
    n = weights.shape[0]
    for i in range(x.shape[0]):
        xi = x[i]
        dx = xi - xl
        normal = preload + friction * abs(k_layered * xi)
        total = k_layered * xi
        for j in range(n):
            zj = state[1 + j] + k_element * dx
            limit = weights[j] * normal
            if zj > limit:
                zj = limit
            elif zj < -limit:
                zj = -limit
            state[1 + j] = zj
            total += zj
        xl = xi
        out[i] = total
    state[0] = xl


def _history(x: ArrayLike) -> FloatArray:
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.ndim != 1 or not np.isfinite(arr).all():
        raise SignalError("a spring's displacement history must be 1-D and finite")
    return arr


@dataclass(frozen=True)
class BoucWenSpring:
    """Bouc-Wen hysteretic spring (n = 1, see the module docstring).

    Parameters
    ----------
    k : float
        Initial stiffness [N/m].
    alpha : float
        Post-yield stiffness ratio, ``0 <= alpha <= 1`` (alpha k is the slope far from a
        reversal).
    beta, gamma : float
        Shape parameters [1/m], ``beta >= |gamma|``; z saturates at ``1 / (beta + gamma)``.

    Examples
    --------
    >>> s = BoucWenSpring(k=4.5e6, alpha=0.32, beta=365.0, gamma=365.0)
    >>> round(float(s.force([-0.032])[0]))
    -50272
    """

    k: float
    alpha: float
    beta: float
    gamma: float

    def __post_init__(self) -> None:
        owner = type(self).__name__
        if not (math.isfinite(self.k) and self.k > 0):
            raise ConfigError(owner, "k", self.k, "a finite positive stiffness [N/m]")
        if not 0.0 <= self.alpha <= 1.0:
            raise ConfigError(owner, "alpha", self.alpha, "a stiffness ratio in [0, 1]")
        if not (math.isfinite(self.beta) and self.beta >= abs(self.gamma)):
            raise ConfigError(owner, "beta", self.beta, "beta >= |gamma| [1/m] (stable loop)")

    def stepper(self) -> SpringStepper:
        """A stateful stepper from the virgin state (x = 0, z = 0)."""
        return SpringStepper(self, np.zeros(2))

    def force(self, x: ArrayLike) -> FloatArray:
        """Force history [N] for a displacement history [m], from the virgin state."""
        return self.stepper().advance(x)

    def _run(self, x: FloatArray, state: FloatArray, out: FloatArray) -> None:
        _bouc_wen_run(x, self.k, self.alpha, self.beta, self.gamma, state, out)


@dataclass(frozen=True)
class StickSlipSpring:
    """Multi-leaf stack with Coulomb friction between the blades (see the module docstring).

    Parameters
    ----------
    k_layered : float
        Stiffness of the layered beam, every interface slipping [N/m] (Kat (2012) App. B).
    k_stick : float
        Stiffness of the stuck stack right after a reversal [N/m], ``k_stick >= k_layered``.
    interfaces : int
        Sliding interfaces (blades - 1).
    friction : float
        Slip force of all interfaces together per unit layered force [-].
    preload : float
        Slip force of all interfaces together at zero load [N] (the clamp).

    Examples
    --------
    >>> s = StickSlipSpring(1.31e6, 4.5e6, 7, friction=0.1, preload=300.0)
    >>> round(float(s.force([-0.032])[0]))
    -46412
    """

    k_layered: float
    k_stick: float
    interfaces: int
    friction: float = 0.0
    preload: float = 0.0

    def __post_init__(self) -> None:
        owner = type(self).__name__
        if not (math.isfinite(self.k_layered) and self.k_layered > 0):
            raise ConfigError(owner, "k_layered", self.k_layered, "a positive stiffness [N/m]")
        if not (math.isfinite(self.k_stick) and self.k_stick >= self.k_layered):
            raise ConfigError(owner, "k_stick", self.k_stick, "a stiffness >= k_layered")
        if self.interfaces < 1:
            raise ConfigError(owner, "interfaces", self.interfaces, "an integer >= 1")
        for name in ("friction", "preload"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(owner, name, v, "a finite number >= 0")

    @property
    def weights(self) -> FloatArray:
        """Share of the slip force at each interface, ``2 i / (n (n + 1))``."""
        n = self.interfaces
        return 2.0 * np.arange(1, n + 1) / (n * (n + 1))

    def stepper(self) -> SpringStepper:
        """A stateful stepper from the virgin state (x = 0, every interface unloaded)."""
        return SpringStepper(self, np.zeros(1 + self.interfaces))

    def force(self, x: ArrayLike) -> FloatArray:
        """Force history [N] for a displacement history [m], from the virgin state."""
        return self.stepper().advance(x)

    def _run(self, x: FloatArray, state: FloatArray, out: FloatArray) -> None:
        k_element = (self.k_stick - self.k_layered) / self.interfaces
        _stick_slip_run(
            x, self.k_layered, k_element, self.weights, self.preload, self.friction, state, out
        )


class SpringStepper:
    """Advances one of these springs through chunks of a history (any split, same result)."""

    def __init__(self, spring: BoucWenSpring | StickSlipSpring, state: FloatArray) -> None:
        self.spring = spring
        self._state = state

    def step(self, x: float) -> float:
        """Move to displacement x [m] and return the force [N]."""
        return float(self.advance([x])[0])

    def advance(self, x: ArrayLike) -> FloatArray:
        """Move through a chunk of displacements [m] and return their forces [N]."""
        arr = _history(x)
        out = np.empty_like(arr)
        self.spring._run(arr, self._state, out)
        return out


def loop_energy(x: ArrayLike, force: ArrayLike) -> float:
    """Energy dissipated over a closed displacement history [J]: the loop area, trapezoid rule.

    Positive for a passive spring driven around a closed cycle.
    """
    xa, fa = np.asarray(x, dtype=np.float64), np.asarray(force, dtype=np.float64)
    return float(np.sum(0.5 * (fa[1:] + fa[:-1]) * np.diff(xa)))
