"""Cross-validated fits of a characterisation programme: fit on training runs, score on the rest.

As Kat (2012) Ch 3 and 5: every EPLS formulation is fitted (:func:`rigdaq.analysis.fit.fit_epls`)
and every network trained (:func:`rigdaq.analysis.nn.train_neural_spring`) on each training run,
then predicts the force of every other run at the same hanger position from its displacement
alone; the prediction is scored with Sprague & Geers, Russell and m%RE. The parameter summary
puts the spread of each parameter across the training signals beside the within-fit sigma: the
spread is the uncertainty a user should quote (the larger of the two).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rigdaq.analysis import metrics as mt
from rigdaq.analysis.epls import MODELS
from rigdaq.analysis.fit import FitResult, fit_epls
from rigdaq.analysis.nn import NeuralSpring, train_neural_spring
from rigdaq.characterise.programme import Programme
from rigdaq.report.outputs import Progress
from rigdaq.report.run_data import RunData, load_run, signal_window

__all__ = [
    "EPLS_NAMES",
    "NN_INPUTS",
    "ParameterSummary",
    "Validation",
    "cross_validate",
    "parameter_summary",
    "validate_programme",
]

FloatArray = NDArray[np.float64]
EPLS_NAMES = tuple(MODELS)
NN_INPUTS = {"nn-velocity": "velocity", "nn-play": "play"}
Predictor = Callable[[FloatArray], FloatArray]
Window = tuple[FloatArray, FloatArray, NDArray[np.intp]]
"""x, force and the rows of a run's signal window."""


@dataclass(frozen=True)
class Validation:
    """One model trained on one run and scored on another (or on its own: ``own``)."""

    model: str
    trained_on: str
    validated_on: str
    metrics: dict[str, float]
    rms: float
    predicted: FloatArray

    @property
    def own(self) -> bool:
        """Scored on the data it was fitted to (not a validation)."""
        return self.trained_on == self.validated_on


@dataclass(frozen=True)
class ParameterSummary:
    """One EPLS parameter over the training signals.

    ``mean`` and ``spread`` (sample standard deviation across the signals' fits), ``sigma`` the
    largest within-fit one-sigma of those fits (bootstrap where made, else Jacobian; ``inf`` or
    ``nan`` if any fit could not determine it), ``quote`` the larger of spread and sigma.
    """

    model: str
    parameter: str
    values: tuple[float, ...]
    mean: float
    spread: float
    sigma: float

    @property
    def ratio(self) -> float:
        """spread / sigma: above about 2 the signals disagree beyond one fit's uncertainty."""
        return self.spread / self.sigma if np.isfinite(self.sigma) and self.sigma > 0 else np.nan

    @property
    def quote(self) -> float:
        """The uncertainty to quote: the larger of the spread and the within-fit sigma."""
        return float(np.fmax(self.spread, self.sigma)) if np.isfinite(self.sigma) else self.sigma


@dataclass(frozen=True)
class CrossValidation:
    """Fits per model and training run, and every score, at one hanger position."""

    position: str
    training: tuple[str, ...]
    validating: tuple[str, ...]
    fits: dict[tuple[str, str], FitResult]
    validations: tuple[Validation, ...]
    summary: tuple[ParameterSummary, ...]


def _window(run: RunData) -> Window:
    rows = signal_window(run)
    return run.x[rows], run.force[rows], rows


def _network_force(net: NeuralSpring, dt: float, x: FloatArray) -> FloatArray:
    return net.force(x, dt)


def _score(
    model: str, trained: str, validated: str, f: FloatArray, p: FloatArray, floor: float
) -> Validation:
    rms = float(np.sqrt(np.mean((p - f) ** 2)))
    return Validation(model, trained, validated, mt.all_metrics(f, p, floor), rms, p)


@dataclass(frozen=True)
class _Training:
    """How the models are fitted and the networks trained (the options of cross_validate)."""

    models: Sequence[str]
    networks: Sequence[str]
    bootstrap: int
    noise_floor: float
    samples: int
    iterations: int


def _train(
    how: _Training, position: str, trained: str, window: Window, sample_rate: float, say: Progress
) -> tuple[dict[str, FitResult], dict[str, Predictor]]:
    """Every EPLS formulation fitted and every network trained on one run's signal window."""
    x, f, _ = window
    fits: dict[str, FitResult] = {}
    predictors: dict[str, Predictor] = {}
    for model in how.models:
        say(f"{position}: fitting {model} to {trained} ({x.size} samples)")
        fit = fit_epls(x, f, model, bootstrap=how.bootstrap, noise_floor=how.noise_floor)  # type: ignore[arg-type]
        fits[model] = fit
        predictors[model] = fit.build().force
    dt = 1.0 / sample_rate
    step = max(1, x.size // how.samples)
    for name in how.networks:
        say(f"{position}: training {name} on {trained}")
        net = train_neural_spring(
            x[::step], f[::step], inputs=NN_INPUTS[name], dt=dt * step, max_nfev=how.iterations
        )
        predictors[name] = partial(_network_force, net, dt)
    return fits, predictors


def cross_validate(
    runs: dict[str, RunData],
    training: Sequence[str],
    position: str,
    *,
    models: Sequence[str] = EPLS_NAMES,
    networks: Sequence[str] = tuple(NN_INPUTS),
    bootstrap: int = 0,
    noise_floor: float = 25.0,
    train_samples: int = 3000,
    train_iterations: int = 200,
    progress: Progress | None = None,
) -> CrossValidation:
    """Fit and train on each training run, predict and score every run of the position.

    Parameters
    ----------
    runs : dict
        Run name -> the run at this position (:func:`rigdaq.report.run_data.load_run`).
    training : sequence of str
        Names of the runs fitted to; the others validate.
    models, networks : sequence of str
        EPLS formulations and networks (keys of :data:`NN_INPUTS`).
    bootstrap : int
        Branch-bootstrap refits per EPLS fit (0: the Jacobian sigma only).
    train_samples, train_iterations : int
        The networks train on about this many decimated samples with at most this many
        Levenberg-Marquardt evaluations (as ``rigdaq compare``).
    """
    say = progress or (lambda _m: None)
    how = _Training(models, networks, bootstrap, noise_floor, train_samples, train_iterations)
    data = {name: _window(run) for name, run in runs.items()}
    fits: dict[tuple[str, str], FitResult] = {}
    scores: list[Validation] = []
    for trained in training:
        fitted, predictors = _train(
            how, position, trained, data[trained], runs[trained].sample_rate, say
        )
        fits |= {(model, trained): fit for model, fit in fitted.items()}
        for validated, (xv, fv, _) in data.items():
            for model, predict in predictors.items():
                scores.append(_score(model, trained, validated, fv, predict(xv), noise_floor))
    return CrossValidation(
        position=position,
        training=tuple(training),
        validating=tuple(n for n in runs if n not in training),
        fits=fits,
        validations=tuple(scores),
        summary=parameter_summary(fits, training),
    )


def validate_programme(
    programme: Programme,
    recorded: Mapping[str, Path],
    rig_position: str,
    *,
    bootstrap: int = 0,
    networks: Sequence[str] = tuple(NN_INPUTS),
    progress: Progress | None = None,
) -> tuple[dict[str, RunData], tuple[CrossValidation, ...]]:
    """Cross-validate at every hanger position of the programme whose training runs are recorded.

    Parameters
    ----------
    recorded : mapping
        Run key (``<position>/<name>``) -> its run directory (what the programme has recorded).
    rig_position : str
        The rig file's hanger position (that of the runs which name none).

    Returns
    -------
    runs : dict
        Every run read, by key.
    results : tuple of CrossValidation
        One per position analysed, in the programme's order.
    """
    runs: dict[str, RunData] = {}
    results = []
    for pos in programme.positions(rig_position):
        at = [r for r in programme.runs if (r.position or rig_position) == pos]
        keys = {r.name: r.key(rig_position) for r in at}
        here = {name: recorded[k] for name, k in keys.items() if k in recorded}
        if not all(t in here for t in programme.training):
            continue
        data = {name: load_run(p) for name, p in here.items()}
        runs.update({f"{pos}/{n}": d for n, d in data.items()})
        results.append(
            cross_validate(
                data,
                programme.training,
                pos,
                bootstrap=bootstrap,
                networks=networks,
                progress=progress,
            )
        )
    return runs, tuple(results)


def parameter_summary(
    fits: dict[tuple[str, str], FitResult], training: Sequence[str]
) -> tuple[ParameterSummary, ...]:
    """Mean, spread across the training signals and the largest within-fit sigma, per parameter."""
    out = []
    for model in dict.fromkeys(m for m, _ in fits):
        chosen = [fits[(model, t)] for t in training if (model, t) in fits]
        for key in chosen[0].params:
            values = np.array([c.params[key] for c in chosen])
            sigmas = np.array([(c.bootstrap or c.uncertainty)[key] for c in chosen])
            sigma = float("nan") if np.isnan(sigmas).any() else float(sigmas.max())
            spread = float(np.std(values, ddof=1)) if values.size > 1 else float("nan")
            out.append(
                ParameterSummary(
                    model, key, tuple(float(v) for v in values), float(values.mean()), spread, sigma
                )
            )
    return tuple(out)
