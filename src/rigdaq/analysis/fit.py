"""Fit an EPLS model to a force-displacement record: thesis estimates, then least squares.

Kat (2012) Ch 3 section 2 (Fig 3.20) reads k, kL, kUL and the yield fraction off the branches
of a record; :func:`fit_epls` does that automatically for the initial estimates
(:mod:`rigdaq.analysis.fit_start`) and then refines every parameter by least squares on the
whole force history.

Method
------
The least squares (scipy ``least_squares``, trust-region reflective) minimise
sum (F_model - F)^2 over the whole history in the variables kUL, kL - kUL, k - kL (all
>= 0, so k > kL >= kUL holds) and fy in [0.05, 1]. Standard deviations come from
s^2 (J^T J)^+ with s^2 the residual variance, over the variables off their bounds; a
parameter along a null direction of J gets ``inf``, one set by a variable held at its bound
``nan``. Residuals of a hysteresis fit are correlated, so read them as a lower bound; the
branch bootstrap keeps the correlation within a branch and is the more honest figure when
noise is not white (drift, a slow offset).

Below fy* = kUL (k - kL) / (kL (k - kUL)) fy does not change the force (the fy plateau,
:func:`rigdaq.analysis.fit_status.fy_plateau`), so a start there never moves. The
elastic-nonlinear fit therefore starts from the best point of a profile over fy above the
plateau, and refits from the profile if it still ends in the plateau.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from rigdaq.analysis import fit_status as fs
from rigdaq.analysis import metrics as mt
from rigdaq.analysis.epls import MODELS, ElasticLinear, ElasticNonlinear, SmoothEPLS
from rigdaq.analysis.fit_start import initial_estimates, noise_sigma
from rigdaq.analysis.loops import Record, split_record
from rigdaq.errors import SignalError

__all__ = ["FitResult", "fit_epls"]

ModelName = Literal["elastic-linear", "elastic-nonlinear", "smooth"]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FitResult:
    """Fitted EPLS parameters with one-sigma uncertainties and fit diagnostics.

    Attributes
    ----------
    model : str
        "elastic-linear", "elastic-nonlinear" or "smooth".
    params, uncertainty, initial : dict
        Fitted values, their standard deviations (from the least-squares Jacobian) and the
        thesis-procedure starting values, keyed k, kL, kUL (and fy) in N/m.
    bootstrap : dict
        Standard deviations from a bootstrap over the record's branches (empty unless asked
        for, see :func:`fit_epls`); ``bootstrap_rounds`` refits were made.
    rms, max_error : float
        Root-mean-square and largest absolute force error of the fit [N].
    metrics : dict
        Sprague & Geers, Russell and m%RE (m%REm and m%REs at 10 %) of the fitted force against
        the measured one, in percent (:mod:`rigdaq.analysis.metrics`).
    status : FitStatus
        Convergence, iterations, cost, active bounds, undetermined parameters, the halves' fits.
    warnings : tuple of FitWarning
        Named reasons not to trust the fit (:mod:`rigdaq.analysis.fit_status`); a sigma is
        ``inf`` along a direction the data do not constrain and ``nan`` for a parameter held at
        a bound, never 0. ``status.undetermined`` also holds the parameters whose sigma
        (Jacobian or bootstrap) is above ``fit_status.UNDETERMINED_FRACTION`` of their value, and
        k and fy where the loop kL - kUL is not established (their sigma is then as computed).
    """

    model: str
    params: dict[str, float]
    uncertainty: dict[str, float]
    initial: dict[str, float]
    rms: float
    max_error: float
    n_samples: int
    status: fs.FitStatus
    metrics: dict[str, float] = field(default_factory=dict)
    bootstrap: dict[str, float] = field(default_factory=dict)
    bootstrap_rounds: int = 0
    warnings: tuple[fs.FitWarning, ...] = ()

    @property
    def causes(self) -> tuple[str, ...]:
        """The causes of the warnings (``model-error``, ``drift``, ``pinned`` ...)."""
        return tuple(w.cause for w in self.warnings)

    def build(self) -> ElasticLinear | ElasticNonlinear | SmoothEPLS:
        """The fitted model, ready for ``.force(x)``."""
        return MODELS[self.model](**self.params)


def _to_theta(p: dict[str, float], scale: float) -> FloatArray:
    """Ordered parameters -> free variables (kUL, kL - kUL, k - kL [, fy]), all >= 0."""
    th = [p["kUL"] / scale, (p["kL"] - p["kUL"]) / scale, (p["k"] - p["kL"]) / scale]
    if "fy" in p:
        th.append(p["fy"])
    return np.asarray(th)


def _jacobian_map(n: int, scale: float) -> FloatArray:
    """d(k, kL, kUL[, fy]) / d(theta): the linear map back from the free variables."""
    a = np.zeros((n, n))
    a[0, :3] = scale  # k = kUL + (kL - kUL) + (k - kL)
    a[1, :2] = scale
    a[2, 0] = scale
    if n == 4:
        a[3, 3] = 1.0
    return a


def _from_theta(th: FloatArray, scale: float) -> dict[str, float]:
    vals = _jacobian_map(th.size, scale) @ th
    keys = ["k", "kL", "kUL", "fy"][: th.size]
    return dict(zip(keys, (float(v) for v in vals), strict=True))


def fit_epls(
    x: ArrayLike,
    force: ArrayLike,
    model: ModelName = "elastic-nonlinear",
    *,
    threshold: float | None = None,
    noise_floor: float = 25.0,
    bootstrap: int = 0,
    seed: int = 0,
    halves: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> FitResult:
    """Fit an EPLS model to a measured force-displacement record.

    Parameters
    ----------
    x, force : array_like
        Displacement [m] and spring force [N] histories of equal length, compression negative.
    model : {"elastic-nonlinear", "elastic-linear", "smooth"}
        Formulation (see :mod:`rigdaq.analysis.epls`); "smooth" fits k, kL, kUL at the default
        sharpness.
    threshold : float, optional
        Turning-point hysteresis on x [m] (default 2 % of the range, see
        :func:`rigdaq.analysis.loops.split_record`).
    noise_floor : float, default 25.0
        Measured |F| below this is set to 0 for m%RE (the thesis used 25 N, Ch 5).
    bootstrap : int, default 0
        Bootstrap refits over branches (0: none). Each round draws the record's branches with
        replacement and refits from the fitted values; the model still runs over the whole
        history (an EPLS force depends on all of it), each sample's squared residual weighted by
        the times its branch was drawn. Needs at least 4 branches.
    seed : int
        Seed of the bootstrap draws (the result is reproducible).
    halves : bool, default True
        Also fit each half of the record (split at the turning point nearest the middle) and
        warn ``drift`` when they disagree (:mod:`rigdaq.analysis.fit_status`).
    progress : callable, optional
        Called ``progress(done, total)`` after each bootstrap round.

    Returns
    -------
    FitResult
        With ``status`` (convergence, cost, iterations, active bounds, undetermined
        parameters) and ``warnings`` (named causes, :mod:`rigdaq.analysis.fit_status`).

    The method (least squares, sigmas, the fy plateau) is described in the module docstring.
    """
    xa, fa = _histories(x, force, model)
    record = split_record(xa, threshold)
    p0 = initial_estimates(xa, fa, record, model)
    n = len(p0)
    bounds = (np.array([1e-3, 0.0, 1e-3, 0.05][:n]), np.array([np.inf, np.inf, np.inf, 1.0][:n]))
    problem = _Problem(MODELS[model], xa, fa, record, p0["kL"], bounds)
    sol, starts = _solve(problem, np.clip(_to_theta(p0, problem.scale), *bounds))
    boot = _bootstrap(problem, sol.x, bootstrap, seed, progress)
    split = _halves(problem, sol.x) if halves else {}
    return _result(model, problem, p0, sol, starts, boot, split, noise_floor)


def _histories(x: ArrayLike, force: ArrayLike, model: str) -> tuple[FloatArray, FloatArray]:
    """The record as float arrays, refused (SignalError) unless a known model's fit can use it."""
    xa = np.asarray(x, dtype=np.float64)
    fa = np.asarray(force, dtype=np.float64)
    if model not in MODELS:
        raise SignalError(f"unknown EPLS model {model!r}; valid: {', '.join(MODELS)}")
    if xa.size == 0 or fa.size == 0:
        raise SignalError("no samples to fit")
    if xa.shape != fa.shape or xa.ndim != 1:
        raise SignalError(f"x and force must be equal 1-D histories, got {xa.shape}, {fa.shape}")
    if not (np.isfinite(xa).all() and np.isfinite(fa).all()):
        raise SignalError("x or force contains NaN or Inf")
    return xa, fa


@dataclass(frozen=True)
class _Problem:
    """One record's least squares in the free variables theta (:func:`_to_theta`, stiffnesses
    in units of ``scale``, the start's kL) within ``bounds``."""

    model: type[ElasticLinear] | type[ElasticNonlinear] | type[SmoothEPLS]
    x: FloatArray
    force: FloatArray
    record: Record
    scale: float
    bounds: tuple[FloatArray, FloatArray]

    def residual(self, th: FloatArray) -> FloatArray:
        """Model force minus measured force over the whole history."""
        return self.model(**_from_theta(th, self.scale)).force(self.x) - self.force


def _result(
    model: str,
    problem: _Problem,
    p0: dict[str, float],
    sol: Any,
    starts: int,
    boot: FloatArray | None,
    halves: dict[str, tuple[float, float, float, float]],
    noise_floor: float,
) -> FitResult:
    """The fit's parameters, their sigmas, its status and warnings from the solution ``sol``."""
    params = _from_theta(sol.x, problem.scale)
    a = _jacobian_map(sol.x.size, problem.scale)
    active = _at_bound(sol, problem.bounds)
    jac_sd, boot_sd = _sigmas(sol, active, a, boot, list(params))
    loop = _loop(sol, active, boot, problem.scale)
    why = fs.undetermined_reasons(params, [jac_sd, boot_sd], loop)
    r = sol.fun
    rms = float(np.sqrt(np.mean(r**2)))
    noise = np.hypot(noise_sigma(problem.force), params["k"] * noise_sigma(problem.x))
    status = fs.FitStatus(
        converged=bool(sol.status > 0),
        message=str(sol.message),
        iterations=int(sol.nfev),
        cost=float(sol.cost),
        starts=starts,
        noise=float(noise),
        pinned=tuple(fs.constraint(int(i), float(sol.x[i])) for i in np.flatnonzero(active)),
        undetermined=tuple(why),
        halves=halves,
    )
    fa = problem.force
    return FitResult(
        model=model,
        params=params,
        uncertainty=jac_sd,
        initial=p0,
        rms=rms,
        max_error=float(np.max(np.abs(r))),
        n_samples=int(r.size),
        metrics=mt.all_metrics(fa, fa + r, noise_floor),
        bootstrap=boot_sd,
        bootstrap_rounds=0 if boot is None else boot.shape[0],
        status=status,
        warnings=fs.fit_warnings(status, rms, float(np.max(np.abs(fa))), why),
    )


def _sigmas(
    sol: Any, active: NDArray[np.bool_], a: FloatArray, boot: FloatArray | None, keys: list[str]
) -> tuple[dict[str, float], dict[str, float]]:
    """Each parameter's sigma from the Jacobian and from the bootstrap (empty without one)."""
    sd, _ = fs.sigmas(sol.jac, sol.fun, a, active)
    boot_sd: dict[str, float] = {}
    if boot is not None:
        spread = np.std(boot @ a.T, axis=0, ddof=1)
        spread = np.where(np.isfinite(sd), spread, sd)  # undetermined / pinned stay so
        boot_sd = dict(zip(keys, (float(v) for v in spread), strict=True))
    return dict(zip(keys, (float(v) for v in sd), strict=True)), boot_sd


def _loop(
    sol: Any, active: NDArray[np.bool_], boot: FloatArray | None, scale: float
) -> tuple[float, float]:
    """The loop width kL - kUL (free variable 1) and the larger of its Jacobian and bootstrap
    sigmas (``nan`` where it is held at its bound)."""
    sd, _ = fs.sigmas(sol.jac, sol.fun, np.eye(sol.x.size), active)
    width_sd = float(sd[1]) * scale
    if boot is not None and np.isfinite(width_sd):
        width_sd = max(width_sd, float(np.std(boot[:, 1], ddof=1)) * scale)
    return float(sol.x[1]) * scale, width_sd


def _solve(problem: _Problem, th0: FloatArray) -> tuple[Any, int]:
    """Least squares from the start (and from the fy profile's best point, elastic-nonlinear)."""
    residual, bounds, scale = problem.residual, problem.bounds, problem.scale
    if th0.size < 4:
        return least_squares(residual, th0, bounds=bounds, method="trf"), 1
    th0 = _profile_start(problem, th0)
    sol = least_squares(residual, th0, bounds=bounds, method="trf")
    p = _from_theta(sol.x, scale)
    if p["fy"] > fs.fy_plateau(p["k"], p["kL"], p["kUL"]) + _PLATEAU_MARGIN:
        return sol, 1
    again = least_squares(residual, _profile_start(problem, sol.x), bounds=bounds, method="trf")
    return (again if again.cost < sol.cost else sol), 2


def _at_bound(sol: Any, bounds: tuple[FloatArray, FloatArray]) -> NDArray[np.bool_]:
    """Free variables the solver holds at a bound, or left within 1e-6 of one."""
    near = [np.isfinite(b) & (np.abs(sol.x - b) <= 1e-6 * (1.0 + np.abs(b))) for b in bounds]
    return np.asarray((sol.active_mask != 0) | near[0] | near[1])


_PLATEAU_MARGIN = 0.01
_PROFILE_POINTS = 9


def _profile_start(problem: _Problem, th: FloatArray) -> FloatArray:
    """The start with the best fy of a profile above the plateau (stiffnesses held)."""
    bounds = problem.bounds
    p = _from_theta(th, problem.scale)
    lo = min(max(fs.fy_plateau(p["k"], p["kL"], p["kUL"]), bounds[0][3]), 0.98)
    grid = lo + (1.0 - lo) * np.arange(1, _PROFILE_POINTS + 1) / (_PROFILE_POINTS + 1)
    candidates = [th] + [np.array([*th[:3], g]) for g in grid]
    costs = [float(np.sum(problem.residual(c) ** 2)) for c in candidates]
    return np.clip(candidates[int(np.argmin(costs))], *bounds)


def _halves(problem: _Problem, theta: FloatArray) -> dict[str, tuple[float, float, float, float]]:
    """(value, sigma) of each parameter fitted to each half of the record, split at the turning
    point nearest the middle; the model runs over the whole history, the residuals of the other
    half weigh nothing. Empty when the record has fewer than 4 turning points."""
    tps = problem.record.turning_points
    n = int(tps[-1]) + 1
    if tps.size < 5:
        return {}
    residual, bounds = problem.residual, problem.bounds
    a = _jacobian_map(theta.size, problem.scale)
    keys = list(_from_theta(theta, problem.scale))
    split = int(tps[np.argmin(np.abs(tps - n / 2))])
    idx = np.arange(n)
    out: list[tuple[FloatArray, FloatArray]] = []
    for w in (idx < split, idx >= split):
        weight = w.astype(np.float64)
        sol = least_squares(
            lambda th, w=weight: residual(th) * w, theta, bounds=bounds, method="trf"
        )
        sd, _ = fs.sigmas(sol.jac, sol.fun, a, _at_bound(sol, bounds))
        out.append((a @ sol.x, sd))
    (v1, s1), (v2, s2) = out
    return {k: (float(v1[i]), float(s1[i]), float(v2[i]), float(s2[i])) for i, k in enumerate(keys)}


def _bootstrap(
    problem: _Problem,
    theta: FloatArray,
    rounds: int,
    seed: int,
    progress: Callable[[int, int], None] | None,
) -> FloatArray | None:
    """Refits over branches drawn with replacement: (rounds, n_theta) fitted variables."""
    if rounds <= 0:
        return None
    tps = problem.record.turning_points
    n_branch = tps.size - 1
    if rounds == 1 or n_branch < 4:
        raise SignalError(
            f"bootstrap needs at least 2 rounds over at least 4 branches; asked {rounds} "
            f"rounds, the record has {n_branch} branches"
        )
    # sample i belongs to branch j when tps[j] <= i < tps[j + 1] (the last sample to the last)
    branch = np.searchsorted(tps[1:-1], np.arange(int(tps[-1]) + 1), side="right")
    residual, bounds = problem.residual, problem.bounds
    rng = np.random.default_rng(seed)
    out = np.empty((rounds, theta.size))
    for b in range(rounds):
        drawn = rng.multinomial(n_branch, np.full(n_branch, 1.0 / n_branch))
        w = np.sqrt(drawn[branch].astype(np.float64))
        sol = least_squares(lambda th, w=w: residual(th) * w, theta, bounds=bounds, method="trf")
        out[b] = sol.x
        if progress is not None:
            progress(b + 1, rounds)
    return out
