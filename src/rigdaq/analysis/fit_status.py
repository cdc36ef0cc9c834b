"""Honest EPLS fits: the status of a least-squares fit, its uncertainties and named warnings.

A fit can look exact and be worthless: a parameter the data cannot determine (fy on purely
elastic data, or in the fy plateau of :func:`fy_plateau`) has a zero Jacobian column, and a
pseudo-inverse then reports a sigma of 0; a parameter held at a bound gets whatever the other
directions give it. Here such parameters get ``inf`` (undetermined) or ``nan`` (pinned), never 0,
and every fit carries warnings with a machine-readable cause:

- ``model-error``: the rms residual is more than :data:`MODEL_ERROR_RATIO` times the noise
  estimate (the model cannot follow the data: another hysteresis law, a nonlinear layered
  region);
- ``drift``: fits of the two halves of the record disagree beyond their uncertainty and by more
  than :data:`DRIFT_RELATIVE` (the spring changed during the record, or the model error depends
  on the amplitude);
- ``pinned``: a constraint of the fit is active (``kL = kUL``, ``k = kL``, a bound on kUL or fy);
- ``undetermined``: the data do not constrain a parameter: its sigma is infinite, or its sigma
  (Jacobian or bootstrap) is above :data:`UNDETERMINED_FRACTION` of its value, or it acts only
  through a hysteresis loop (:data:`LOOP_PARAMETERS`) the data do not establish;
- ``not-converged``: the optimiser stopped without meeting its tolerances.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "DRIFT_PARAMETERS",
    "DRIFT_RELATIVE",
    "DRIFT_SIGMAS",
    "LOOP_PARAMETERS",
    "MODEL_ERROR_RATIO",
    "UNDETERMINED_FRACTION",
    "FitStatus",
    "FitWarning",
    "constraint",
    "fit_warnings",
    "fy_plateau",
    "sigmas",
    "undetermined_reasons",
]

FloatArray = NDArray[np.float64]

MODEL_ERROR_RATIO = 3.0
"""rms residual / noise estimate above which a fit warns ``model-error``."""
DRIFT_SIGMAS = 5.0
"""Combined one-sigma distances between the halves' fits above which a fit warns ``drift``."""
DRIFT_PARAMETERS = ("k", "kL", "kUL")
"""The parameters compared between the halves: a spring that changes changes its stiffness; fy
follows the amplitude content of each half and would flag a constant spring."""
DRIFT_RELATIVE = 0.01
"""...and the relative difference above which it does: the Jacobian sigma is a lower bound when
the residuals are correlated (servo lag, transducer noise through k at a reversal), so on the
virtual rig the halves of one constant spring differ by several of them, though by under 0.5 %."""
UNDETERMINED_FRACTION = 0.5
"""A one-sigma (Jacobian or bootstrap) above this fraction of a parameter's value makes it
``undetermined``: a value known to worse than +-50 % at one sigma has neither its size nor, at
two sigma, its sign established. The loop width kL - kUL is held to the same rule."""
LOOP_PARAMETERS = ("k", "fy")
"""The parameters that act only through the hysteresis loop: the solid beam after a reversal
(k) and where it yields (fy) bridge the layered lines, kL - kUL apart. Where that width is not
established (within 2 sigma of 0, :data:`UNDETERMINED_FRACTION`) they are not measured, whatever
their own sigma says (on elastic data with noise a spurious loop of a few N/m can give k a sigma
of 2 %)."""
RANK_RTOL = 1e-6
"""Singular values of the column-scaled Jacobian below this fraction of the largest are null."""

CONSTRAINTS = ("kUL at its lower bound", "kL = kUL", "k = kL", "fy at its lower bound")
"""What an active lower bound on each free variable (kUL, kL - kUL, k - kL, fy) means."""
OWNER = (2, 1, 0, 3)
"""Index in (k, kL, kUL, fy) of the parameter each free variable sets (kUL, kL - kUL, k - kL,
fy): its sigma is undefined (nan) when that variable is held at its bound."""


@dataclass(frozen=True)
class FitWarning:
    """One reason not to trust a fit: a ``cause`` (see the module docstring) and a sentence."""

    cause: str
    message: str

    def __str__(self) -> str:
        return f"{self.cause}: {self.message}"


@dataclass(frozen=True)
class FitStatus:
    """How the least squares ended.

    Attributes
    ----------
    converged : bool
        The optimiser met a tolerance (scipy ``status > 0``).
    message : str
        The optimiser's own message.
    iterations : int
        Residual evaluations of the accepted fit (scipy ``nfev``).
    cost : float
        Half the sum of squared residuals [N^2].
    starts : int
        Starting points tried (the fy profile may add some, see :func:`fy_plateau`).
    noise : float
        Noise estimate [N]: the force noise and the displacement noise through k,
        ``hypot(sigma_F, k sigma_x)``, each robust from second differences (the displacement
        noise moves the model, the force noise the measurement).
    pinned : tuple of str
        Active constraints (:data:`CONSTRAINTS`).
    undetermined : tuple of str
        Parameters the data do not determine (:func:`undetermined_reasons`).
    halves : dict
        (value, sigma, value, sigma) of each parameter fitted to the first and to the second
        half of the record (empty if not made).
    """

    converged: bool
    message: str
    iterations: int
    cost: float
    starts: int = 1
    noise: float = 0.0
    pinned: tuple[str, ...] = ()
    undetermined: tuple[str, ...] = ()
    halves: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)


def constraint(index: int, value: float) -> str:
    """The active constraint of free variable ``index`` at ``value`` (fy's upper bound: 1)."""
    return "fy = 1" if index == 3 and value > 0.5 else CONSTRAINTS[index]


def fy_plateau(k: float, kL: float, kUL: float) -> float:
    """The yield fraction below which fy stops affecting an unloading branch.

    From a turning point on the loading line F = kL x, the solid line of slope k meets the
    unloading line F = kUL x at the force fraction
    ``fy* = kUL (k - kL) / (kL (k - kUL))`` of the turning-point force; a yield force below that
    (fy < fy*) is never reached, the branch is elastic-linear (Table 3.1) and the force does not
    depend on fy. On purely elastic data (kL = kUL) fy* = 1: fy is undetermined.

    Examples
    --------
    >>> round(fy_plateau(4.5e6, 1.56e6, 1.30e6), 4)
    0.7656
    """
    return kUL * (k - kL) / (kL * (k - kUL))


def sigmas(
    jac: FloatArray,
    residual: FloatArray,
    to_params: FloatArray,
    active: NDArray[np.bool_],
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """One-sigma uncertainty of each parameter, and which ones the data do not determine.

    Parameters
    ----------
    jac : (n, p) array
        Jacobian of the residuals in the free variables.
    residual : (n,) array
        Residuals at the solution (zero rows carry no weight).
    to_params : (p, p) array
        Linear map from the free variables to the parameters.
    active : (p,) bool array
        Free variables held at a bound.

    Returns
    -------
    sigma : (p,) array
        ``sqrt(diag(A C A^T))`` with C = s^2 (J^T J)^+ over the variables off their bounds;
        ``inf`` where a parameter has a component along a null direction of J, ``nan`` where
        the variable it owns (:data:`OWNER`) is at a bound.
    undetermined : (p,) bool array
        The parameters with ``inf``.

    Notes
    -----
    The columns of J are scaled to unit norm before the SVD, so the rank test
    (:data:`RANK_RTOL`) does not depend on the parameters' units.
    """
    free = ~active
    if not free.any():
        return np.full(to_params.shape[0], np.nan), np.zeros(to_params.shape[0], bool)
    j = jac[:, free]
    norms = np.linalg.norm(j, axis=0)
    scale = np.where(norms > 0.0, norms, 1.0)
    _, s, vt = np.linalg.svd(j / scale, full_matrices=False)
    keep = s > RANK_RTOL * s.max() if s.size and s.max() > 0.0 else np.zeros(s.size, bool)
    used = np.count_nonzero(residual)
    dof = max(int(used) - int(keep.sum()), 1)
    s2 = float(residual @ residual) / dof
    v = vt.T
    cov_scaled = (v[:, keep] / s[keep] ** 2) @ v[:, keep].T * s2
    cov = cov_scaled / np.outer(scale, scale)
    a = to_params[:, free]
    sd = np.sqrt(np.clip(np.einsum("ij,jk,ik->i", a, cov, a), 0.0, None))
    grad = a / scale
    null = v[:, ~keep]
    along = np.abs(grad @ null).max(axis=1) if null.size else np.zeros(a.shape[0])
    undetermined = along > 1e-6 * np.maximum(np.abs(grad).max(axis=1), 1e-300)
    sd = np.where(undetermined, np.inf, sd)
    pinned_owner = np.zeros(a.shape[0], bool)
    pinned_owner[[OWNER[i] for i in np.flatnonzero(active)]] = True
    return np.where(pinned_owner & ~undetermined, np.nan, sd), undetermined


def undetermined_reasons(
    params: dict[str, float],
    spreads: list[dict[str, float]],
    loop: tuple[float, float],
) -> dict[str, str]:
    """The parameters the data do not determine, each with the reason (in ``params`` order).

    Parameters
    ----------
    params : dict
        Fitted values.
    spreads : list of dict
        One-sigma uncertainties by parameter (the Jacobian's, the bootstrap's where made); a
        missing key or ``nan`` (pinned) says nothing.
    loop : (float, float)
        The loop width kL - kUL [N/m] and its largest one-sigma (``nan`` where it is held at
        its bound, kL = kUL: no loop at all).

    Returns
    -------
    dict
        ``name -> reason``: ``sigma infinite``; ``sigma P % of its value`` above
        :data:`UNDETERMINED_FRACTION`; for :data:`LOOP_PARAMETERS`, the loop not established.

    Examples
    --------
    >>> undetermined_reasons({"k": 2.0e6, "kL": 1.4e6}, [{"k": 1.4e7, "kL": 30.0}], (1e4, 60.0))
    {'k': 'sigma 700 % of its value'}
    """
    width, width_sd = loop
    pinned = bool(np.isnan(width_sd))
    loopless = pinned or bool(width_sd > UNDETERMINED_FRACTION * abs(width))
    no_loop = (
        "no loop: kL = kUL" if pinned else f"no loop: kL - kUL = {width:.3g} +- {width_sd:.3g} N/m"
    )
    out: dict[str, str] = {}
    for key, value in params.items():
        sds = [d[key] for d in spreads if key in d and not np.isnan(d[key])]
        if any(np.isinf(sd) for sd in sds):
            out[key] = "sigma infinite"
        elif sds and max(sds) > UNDETERMINED_FRACTION * abs(value):
            out[key] = f"sigma {100.0 * max(sds) / abs(value):.3g} % of its value"
        elif loopless and key in LOOP_PARAMETERS:
            out[key] = no_loop
    return out


def fit_warnings(
    status: FitStatus, rms: float, peak: float, undetermined: dict[str, str]
) -> tuple[FitWarning, ...]:
    """The named causes not to trust a fit (see the module docstring), from its ``status``, rms
    residual and largest |force| ``peak`` [N] and the reasons of its undetermined parameters."""
    out = []
    if not status.converged:
        out.append(FitWarning("not-converged", status.message))
    noise = max(status.noise, 1e-5 * peak)
    if noise > 0.0 and rms > MODEL_ERROR_RATIO * noise:
        out.append(
            FitWarning(
                "model-error",
                f"rms residual {rms:.4g} N is {rms / noise:.3g} x the noise estimate "
                f"{status.noise:.3g} N: the model cannot follow the data",
            )
        )
    apart = []
    for key, (v1, s1, v2, s2) in status.halves.items():
        if key not in DRIFT_PARAMETERS:
            continue
        combined = float(np.hypot(s1, s2))
        big = abs(v1 - v2) > DRIFT_RELATIVE * 0.5 * abs(v1 + v2)
        if np.isfinite(combined) and big and abs(v1 - v2) > DRIFT_SIGMAS * combined:
            apart.append(f"{key} {v1:.5g} vs {v2:.5g} ({abs(v1 - v2) / combined:.3g} sigma)")
    if apart:
        out.append(
            FitWarning(
                "drift",
                "fits of the first and second half disagree: "
                + "; ".join(apart)
                + " (the spring changed during the record, or the model error depends on "
                "the amplitude)",
            )
        )
    if status.pinned:
        out.append(
            FitWarning(
                "pinned",
                f"held at a bound: {', '.join(status.pinned)} (the data want a value the "
                "model forbids; its sigma is undefined)",
            )
        )
    if undetermined:
        out.append(
            FitWarning(
                "undetermined",
                "the data do not determine "
                + ", ".join(f"{key} ({why})" for key, why in undetermined.items())
                + ": do not quote "
                + ("it" if len(undetermined) == 1 else "them"),
            )
        )
    return tuple(out)
