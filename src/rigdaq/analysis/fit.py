"""Fit an EPLS model to a force-displacement record: thesis estimates, then least squares.

Kat (2012) Ch 3 section 2 (Fig 3.20) reads k, kL, kUL and the yield fraction off the branches
of a record; :func:`fit_epls` does that automatically for the initial estimates and then refines
every parameter by least squares on the whole force history.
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
from rigdaq.analysis.loops import Branch, Record, split_record
from rigdaq.errors import CalibrationError, SignalError

__all__ = ["FitResult", "fit_epls", "initial_estimates"]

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


def _noise_sigma(force: FloatArray) -> float:
    """Noise standard deviation from the MAD of second differences (robust to the signal)."""
    d2 = np.diff(force, n=2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def _long_branches(x: FloatArray, record: Record) -> list[Branch]:
    """Branches spanning at least half the outer loop (the thesis reads its lines off those)."""
    span = record.outer.span if record.outer else float(np.ptp(x))
    return [b for b in record.branches if abs(x[b.stop] - x[b.start]) >= 0.5 * span]


def _layered_slope(x: FloatArray, force: FloatArray, picked: list[NDArray[np.intp]]) -> float:
    """Least-squares slope of a line through the origin over the picked samples."""
    idx = np.concatenate(picked) if picked else np.empty(0, np.intp)
    norm = float(np.dot(x[idx], x[idx]))
    if not norm > 0.0:
        raise CalibrationError("no layered branch long enough to fit a layered stiffness")
    return float(np.dot(force[idx], x[idx])) / norm


def _layered_samples(x: FloatArray, b: Branch, loading: bool) -> NDArray[np.intp]:
    """Second half of a branch, on the loading (away from 0) or unloading side."""
    idx = np.arange(b.start, b.stop + 1)
    s = np.abs(x[idx] - x[b.start])
    away = x[idx] * b.direction > 0
    keep = (s > 0.5 * s[-1]) & (away == loading) & (np.abs(x[idx]) > 0.1 * np.abs(x).max())
    return idx[keep]


def _solid_slope(
    x: FloatArray, force: FloatArray, branches: list[Branch], kL: float, kUL: float
) -> float:
    """k: median secant slope from each turning point over its first part (Fig 3.20)."""
    fmax = float(np.abs(force).max())
    slopes = []
    for b in branches:
        f_tp, x_tp = force[b.start], x[b.start]
        if abs(f_tp) < 0.3 * fmax:
            continue
        width = max((kL - kUL) * abs(x_tp), 0.05 * abs(f_tp))
        idx = np.arange(b.start + 1, b.stop + 1)
        df = np.abs(force[idx] - f_tp)
        first_out = np.flatnonzero(df > 0.35 * width)
        end = first_out[0] if first_out.size else idx.size
        win = idx[:end][df[:end] > 0.05 * width]
        if win.size:
            slopes.append(np.median((force[win] - f_tp) / (x[win] - x_tp)))
    if not slopes:
        raise CalibrationError("no turning point with a measurable solid-beam slope")
    return float(np.median(slopes))


def _yield_fraction(
    x: FloatArray, force: FloatArray, branches: list[Branch], k: float, sigma: float
) -> float:
    """fy by Eq 3.4: where an unloading branch leaves the solid line, over its TP force."""
    fmax = float(np.abs(force).max())
    fractions = []
    for b in branches:
        f_tp, x_tp = force[b.start], x[b.start]
        if abs(f_tp) < 0.3 * fmax or x_tp * b.direction >= 0:
            continue
        idx = np.arange(b.start, b.stop + 1)
        dev = np.abs(force[idx] - (f_tp + k * (x[idx] - x_tp)))
        off = np.flatnonzero(dev > max(4.0 * sigma, 0.01 * abs(f_tp)))
        if off.size:
            fractions.append(force[idx[off[0]]] / f_tp)
    return float(np.clip(np.median(fractions), 0.5, 0.99)) if fractions else 0.87


def initial_estimates(
    x: FloatArray, force: FloatArray, record: Record, model: ModelName
) -> dict[str, float]:
    """Starting values by the thesis procedure (Kat (2012) Fig 3.20, Eq 3.4).

    kL and kUL are lines through the origin fitted to the layered halves of the long loading and
    unloading branches; k is the slope from each turning point to where the curve leaves the
    solid line; fy is the force where an unloading branch deviates from that line over its
    turning-point force (Eq 3.4).
    """
    long = _long_branches(x, record)
    kL = _layered_slope(x, force, [_layered_samples(x, b, True) for b in long])
    kUL = _layered_slope(x, force, [_layered_samples(x, b, False) for b in long])
    kL, kUL = max(kL, kUL), min(kL, kUL)
    k = max(_solid_slope(x, force, long, kL, kUL), 1.2 * kL)
    params = {"k": k, "kL": kL, "kUL": kUL}
    if model == "elastic-nonlinear":
        params["fy"] = _yield_fraction(x, force, long, k, _noise_sigma(force))
    return params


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

    Notes
    -----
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
    record = split_record(xa, threshold)
    p0 = initial_estimates(xa, fa, record, model)
    cls = MODELS[model]
    scale = p0["kL"]

    def residual(th: FloatArray) -> FloatArray:
        return cls(**_from_theta(th, scale)).force(xa) - fa

    th0 = _to_theta(p0, scale)
    lower = np.array([1e-3, 0.0, 1e-3, 0.05][: th0.size])
    upper = np.array([np.inf, np.inf, np.inf, 1.0][: th0.size])
    bounds = (lower, upper)
    sol, starts = _solve(residual, np.clip(th0, lower, upper), bounds, scale)
    params = _from_theta(sol.x, scale)
    a = _jacobian_map(th0.size, scale)
    active = _at_bound(sol, bounds)
    sd, _ = fs.sigmas(sol.jac, sol.fun, a, active)
    boot = _bootstrap(residual, sol.x, bounds, record, bootstrap, seed, progress)
    r = sol.fun
    rms = float(np.sqrt(np.mean(r**2)))
    keys = list(params)
    boot_sd: dict[str, float] = {}
    if boot is not None:
        spread = np.std(boot @ a.T, axis=0, ddof=1)
        spread = np.where(np.isfinite(sd), spread, sd)  # undetermined / pinned stay so
        boot_sd = dict(zip(keys, (float(v) for v in spread), strict=True))
    jac_sd = dict(zip(keys, (float(v) for v in sd), strict=True))
    why = fs.undetermined_reasons(params, [jac_sd, boot_sd], _loop(sol, active, boot, scale))
    status = fs.FitStatus(
        converged=bool(sol.status > 0),
        message=str(sol.message),
        iterations=int(sol.nfev),
        cost=float(sol.cost),
        starts=starts,
        noise=float(np.hypot(_noise_sigma(fa), params["k"] * _noise_sigma(xa))),
        pinned=tuple(fs.constraint(int(i), float(sol.x[i])) for i in np.flatnonzero(active)),
        undetermined=tuple(why),
        halves=_halves(residual, sol.x, bounds, record, a, keys) if halves else {},
    )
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
        warnings=_warnings(status, rms, float(np.max(np.abs(fa))), why),
    )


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


def _solve(
    residual: Callable[[FloatArray], FloatArray],
    th0: FloatArray,
    bounds: tuple[FloatArray, FloatArray],
    scale: float,
) -> tuple[Any, int]:
    """Least squares from the start (and from the fy profile's best point, elastic-nonlinear)."""
    if th0.size < 4:
        return least_squares(residual, th0, bounds=bounds, method="trf"), 1
    th0 = _profile_start(residual, th0, bounds, scale)
    sol = least_squares(residual, th0, bounds=bounds, method="trf")
    p = _from_theta(sol.x, scale)
    if p["fy"] > fs.fy_plateau(p["k"], p["kL"], p["kUL"]) + _PLATEAU_MARGIN:
        return sol, 1
    again = least_squares(
        residual, _profile_start(residual, sol.x, bounds, scale), bounds=bounds, method="trf"
    )
    return (again if again.cost < sol.cost else sol), 2


def _at_bound(sol: Any, bounds: tuple[FloatArray, FloatArray]) -> NDArray[np.bool_]:
    """Free variables the solver holds at a bound, or left within 1e-6 of one."""
    near = [np.isfinite(b) & (np.abs(sol.x - b) <= 1e-6 * (1.0 + np.abs(b))) for b in bounds]
    return np.asarray((sol.active_mask != 0) | near[0] | near[1])


_PLATEAU_MARGIN = 0.01
_PROFILE_POINTS = 9


def _profile_start(
    residual: Callable[[FloatArray], FloatArray],
    th: FloatArray,
    bounds: tuple[FloatArray, FloatArray],
    scale: float,
) -> FloatArray:
    """The start with the best fy of a profile above the plateau (stiffnesses held)."""
    p = _from_theta(th, scale)
    lo = min(max(fs.fy_plateau(p["k"], p["kL"], p["kUL"]), bounds[0][3]), 0.98)
    grid = lo + (1.0 - lo) * np.arange(1, _PROFILE_POINTS + 1) / (_PROFILE_POINTS + 1)
    candidates = [th] + [np.array([*th[:3], g]) for g in grid]
    costs = [float(np.sum(residual(c) ** 2)) for c in candidates]
    return np.clip(candidates[int(np.argmin(costs))], *bounds)


def _halves(
    residual: Callable[[FloatArray], FloatArray],
    theta: FloatArray,
    bounds: tuple[FloatArray, FloatArray],
    record: Record,
    a: FloatArray,
    keys: list[str],
) -> dict[str, tuple[float, float, float, float]]:
    """(value, sigma) of each parameter fitted to each half of the record, split at the turning
    point nearest the middle; the model runs over the whole history, the residuals of the other
    half weigh nothing. Empty when the record has fewer than 4 turning points."""
    tps = record.turning_points
    n = int(tps[-1]) + 1
    if tps.size < 5:
        return {}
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


def _warnings(
    status: fs.FitStatus, rms: float, peak: float, undetermined: dict[str, str]
) -> tuple[fs.FitWarning, ...]:
    """The named causes not to trust a fit (:mod:`rigdaq.analysis.fit_status`)."""
    out = []
    if not status.converged:
        out.append(fs.FitWarning("not-converged", status.message))
    noise = max(status.noise, 1e-5 * peak)
    if noise > 0.0 and rms > fs.MODEL_ERROR_RATIO * noise:
        out.append(
            fs.FitWarning(
                "model-error",
                f"rms residual {rms:.4g} N is {rms / noise:.3g} x the noise estimate "
                f"{status.noise:.3g} N: the model cannot follow the data",
            )
        )
    apart = []
    for key, (v1, s1, v2, s2) in status.halves.items():
        if key not in fs.DRIFT_PARAMETERS:
            continue
        combined = float(np.hypot(s1, s2))
        big = abs(v1 - v2) > fs.DRIFT_RELATIVE * 0.5 * abs(v1 + v2)
        if np.isfinite(combined) and big and abs(v1 - v2) > fs.DRIFT_SIGMAS * combined:
            apart.append(f"{key} {v1:.5g} vs {v2:.5g} ({abs(v1 - v2) / combined:.3g} sigma)")
    if apart:
        out.append(
            fs.FitWarning(
                "drift",
                "fits of the first and second half disagree: "
                + "; ".join(apart)
                + " (the spring changed during the record, or the model error depends on "
                "the amplitude)",
            )
        )
    if status.pinned:
        out.append(
            fs.FitWarning(
                "pinned",
                f"held at a bound: {', '.join(status.pinned)} (the data want a value the "
                "model forbids; its sigma is undefined)",
            )
        )
    if undetermined:
        out.append(
            fs.FitWarning(
                "undetermined",
                "the data do not determine "
                + ", ".join(f"{key} ({why})" for key, why in undetermined.items())
                + ": do not quote "
                + ("it" if len(undetermined) == 1 else "them"),
            )
        )
    return tuple(out)


def _bootstrap(
    residual: Callable[[FloatArray], FloatArray],
    theta: FloatArray,
    bounds: tuple[FloatArray, FloatArray],
    record: Record,
    rounds: int,
    seed: int,
    progress: Callable[[int, int], None] | None,
) -> FloatArray | None:
    """Refits over branches drawn with replacement: (rounds, n_theta) fitted variables."""
    if rounds <= 0:
        return None
    tps = record.turning_points
    n_branch = tps.size - 1
    if rounds == 1 or n_branch < 4:
        raise SignalError(
            f"bootstrap needs at least 2 rounds over at least 4 branches; asked {rounds} "
            f"rounds, the record has {n_branch} branches"
        )
    # sample i belongs to branch j when tps[j] <= i < tps[j + 1] (the last sample to the last)
    branch = np.searchsorted(tps[1:-1], np.arange(int(tps[-1]) + 1), side="right")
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
