"""Compiled (numba) kernels of the three EPLS formulations of :mod:`rigdaq.analysis.epls`.

Every kernel advances a displacement history sample by sample from an explicit state and writes
the force. The state is a float64 array of ``STATE_SIZE`` entries::

    [x_last, F_last, direction, x_branch, F_branch]

``direction`` is +1 (x increasing), -1 (x decreasing) or 0 (virgin: nothing moved yet) and
``(x_branch, F_branch)`` is the turning point that started the current branch. Everything else a
branch needs is recomputed from these five numbers by the same arithmetic, so splitting a history
into chunks (or single steps) gives bit-for-bit the force of one call over the whole history.

Within a branch the force is a closed-form function of x (Kat (2012) Ch 3 section 2, Tables 3.1
and 3.3), never an explicit increment, so the result at a sample does not depend on how many
samples lie between it and the turning point: the models are exactly rate-independent.
"""

import math

import numpy as np
from numba import njit

STATE_SIZE = 5
_MODE_CORNER = 0
_MODE_FILLET = 1


@njit(cache=True, inline="always")
def _bound(x: float, d: float, kl: float, kul: float) -> float:
    """Layered line that bounds the force in the direction of motion d (F = kL x or kUL x)."""
    a = kl * x
    b = kul * x
    if d > 0.0:
        return a if a > b else b
    return a if a < b else b


@njit(cache=True, inline="always")
def _target_slope(x0: float, d: float, kl: float, kul: float) -> float:
    """Layered slope of a branch started at x0: kUL when moving towards x = 0, else kL."""
    return kul if x0 * d < 0.0 else kl


@njit(cache=True, inline="always")
def _corner(x0: float, f0: float, k: float, ke: float) -> float:
    """Displacement where the solid line through (x0, f0) meets the layered line F = ke x."""
    return (k * x0 - f0) / (k - ke)


@njit(cache=True)
def _linear_run(
    x: np.ndarray, k: float, kl: float, kul: float, state: np.ndarray, out: np.ndarray
) -> None:
    """Elastic-linear EPLS (Table 3.1): a play operator of slope k between the layered lines."""
    xl, fl, d, x0, f0 = state[0], state[1], state[2], state[3], state[4]
    for i in range(x.shape[0]):
        xi = x[i]
        dx = xi - xl
        if dx != 0.0:
            di = 1.0 if dx > 0.0 else -1.0
            if di != d:
                d, x0, f0 = di, xl, fl
            e = f0 + k * (xi - x0)
            b = _bound(xi, d, kl, kul)
            fl = (e if e < b else b) if d > 0.0 else (e if e > b else b)
            xl = xi
        out[i] = fl
    state[0], state[1], state[2], state[3], state[4] = xl, fl, d, x0, f0


@njit(cache=True)
def _nonlinear_branch(
    x0: float, f0: float, d: float, k: float, kl: float, kul: float, fy: float
) -> tuple[int, float, float, float, float, float]:
    """Yield point and quadratic fillet of one elastic-nonlinear branch (Table 3.3, Eq 3.4).

    Returns ``(mode, xy, Fy, ue, kf, xe)``: mode 0 is the elastic-linear corner, mode 1 the fillet
    F = Fy + k u + (kf - k) u^2 / (2 ue), u = x - xy, which ends at xe = xy + ue.
    """
    ke = _target_slope(x0, d, kl, kul)
    unloading = x0 * d < 0.0
    fyl = fy * f0 if unloading else f0 / fy
    xy = x0 + (fyl - f0) / k
    xc = _corner(x0, f0, k, ke)
    if d * (xc - xy) <= 0.0:
        return _MODE_CORNER, xy, fyl, 0.0, ke, xc
    ue = 2.0 * (xc - xy)
    xe = xy + ue
    kf = ke
    if unloading and d * xe > 0.0:
        # The fillet would pass x = 0, where both layered lines meet: end it at the origin.
        ue = -xy
        xe = 0.0
        kf = 2.0 * fyl / xy - k
    return _MODE_FILLET, xy, fyl, ue, kf, xe


@njit(cache=True)
def _nonlinear_run(
    x: np.ndarray,
    k: float,
    kl: float,
    kul: float,
    fy: float,
    state: np.ndarray,
    out: np.ndarray,
) -> None:
    """Elastic-nonlinear EPLS (Table 3.3) with the quadratic-fillet delta-k law (digest 4)."""
    xl, fl, d, x0, f0 = state[0], state[1], state[2], state[3], state[4]
    mode, xy, fyl, ue, kf, xe = _nonlinear_branch(x0, f0, d, k, kl, kul, fy)
    for i in range(x.shape[0]):
        xi = x[i]
        dx = xi - xl
        if dx != 0.0:
            di = 1.0 if dx > 0.0 else -1.0
            if di != d:
                d, x0, f0 = di, xl, fl
                mode, xy, fyl, ue, kf, xe = _nonlinear_branch(x0, f0, d, k, kl, kul, fy)
            if mode == _MODE_CORNER:
                e = f0 + k * (xi - x0)
                b = _bound(xi, d, kl, kul)
                fl = (e if e < b else b) if d > 0.0 else (e if e > b else b)
            elif d * (xi - xy) <= 0.0:
                fl = f0 + k * (xi - x0)
            elif d * (xi - xe) < 0.0:
                u = xi - xy
                fl = fyl + k * u + (kf - k) * u * u / (2.0 * ue)
            else:
                fl = _bound(xi, d, kl, kul)
            xl = xi
        out[i] = fl
    state[0], state[1], state[2], state[3], state[4] = xl, fl, d, x0, f0


@njit(cache=True, inline="always")
def _transition(xi: float, n: float) -> float:
    """Menegotto-Pinto shape xi / (1 + xi^n)^(1/n) (n = 2 and 4 by square roots: fast).

    Beyond |xi| = 1e12 the shape equals sign(xi) to double precision; returning that avoids
    inf / inf when a branch's span is denormal-small.
    """
    if abs(xi) > 1e12:
        return math.copysign(1.0, xi)
    if n == 4.0:
        x2 = xi * xi
        return xi / math.sqrt(math.sqrt(1.0 + x2 * x2))
    if n == 2.0:
        return xi / math.sqrt(1.0 + xi * xi)
    return xi / (1.0 + xi**n) ** (1.0 / n)


@njit(cache=True)
def _smooth_run(
    x: np.ndarray,
    k: float,
    kl: float,
    kul: float,
    n: float,
    state: np.ndarray,
    out: np.ndarray,
) -> None:
    """Smooth EPLS: a Menegotto-Pinto transition from slope k onto the layered line."""
    xl, fl, d, x0, f0 = state[0], state[1], state[2], state[3], state[4]
    ke = _target_slope(x0, d, kl, kul)
    sc = d * (_corner(x0, f0, k, ke) - x0)
    for i in range(x.shape[0]):
        xi = x[i]
        dx = xi - xl
        if dx != 0.0:
            di = 1.0 if dx > 0.0 else -1.0
            if di != d:
                d, x0, f0 = di, xl, fl
                ke = _target_slope(x0, d, kl, kul)
                sc = d * (_corner(x0, f0, k, ke) - x0)
            if x0 * xi < 0.0 or sc <= 0.0:
                fl = _bound(xi, d, kl, kul)
            else:
                gap = (k - ke) * sc * (1.0 - _transition(d * (xi - x0) / sc, n))
                f = ke * xi - d * gap
                lo = _bound(xi, -1.0, kl, kul)
                hi = _bound(xi, 1.0, kl, kul)
                fl = lo if f < lo else (hi if f > hi else f)
            xl = xi
        out[i] = fl
    state[0], state[1], state[2], state[3], state[4] = xl, fl, d, x0, f0
