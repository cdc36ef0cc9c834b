"""Model comparison of a run: EPLS formulations and NN emulators, every metric and their speed.

Like Kat (2012) Table 5.20 (elastic-nonlinear EPLS against the 2-15-1 network, accuracy and
the time to evaluate the same displacement input) with more models: the three EPLS
formulations, each fitted to the run, and two networks (thesis inputs: displacement and
4-point moving-average velocity; rate-independent inputs: displacement and play operators),
trained on a decimated copy of the same data. Every model is then evaluated on the run's
whole history and timed in the same process.

When the run has several signal steps, the models are also fitted and trained on the first
signal step alone and scored on each of the others (``held_out``), as the thesis validated: a
network scored on the data it was trained on looks 3-40 times better than it predicts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rigdaq.analysis import metrics as mt
from rigdaq.analysis.epls import MODELS
from rigdaq.analysis.fit import fit_epls
from rigdaq.analysis.nn import NeuralSpring, train_neural_spring
from rigdaq.report.markdown import COMPARISON_KEYS, METRIC_HEADERS, table
from rigdaq.report.outputs import Progress, free_stem, write_text
from rigdaq.report.run_data import RunData, load_run, signal_window

__all__ = [
    "COMPARE_HEADERS",
    "Comparison",
    "ModelScore",
    "compare_run",
    "comparison_markdown",
    "write_comparison",
]

FloatArray = NDArray[np.float64]
EPLS_NAMES = tuple(MODELS)
NN_INPUTS = {"nn-velocity": "velocity", "nn-play": "play"}
COMPARE_HEADERS = (
    *METRIC_HEADERS,
    "rms [N]",
    "eval [ms]",
    "samples/s",
    "build [s]",
)


@dataclass(frozen=True)
class ModelScore:
    """One model's accuracy (percent, Kat (2012) ch. 5) and speed on the run.

    ``seconds`` is the best of the timed force evaluations of the whole history (features
    included for the networks); ``build_seconds`` the fit or training time.
    """

    name: str
    metrics: dict[str, float]
    rms: float
    seconds: float
    samples: int
    build_seconds: float

    @property
    def samples_per_second(self) -> float:
        """Force-evaluation throughput."""
        return self.samples / self.seconds


@dataclass(frozen=True)
class Comparison:
    """Scores of every model on one run's signal data, and the settings they were made with."""

    run: RunData
    rows: NDArray[np.intp]
    scores: tuple[ModelScore, ...]
    noise_floor: float
    level: float
    train_samples: int
    train_iterations: int
    predictions: dict[str, FloatArray]
    held_out: tuple[tuple[str, str, ModelScore], ...] = ()
    """(trained on, validated on, score) per held-out signal step and model."""


def _best_time(evaluate: Callable[[], FloatArray], repeats: int) -> tuple[float, FloatArray]:
    """Smallest wall time of ``repeats`` calls (after one warm-up call) and the output."""
    out = evaluate()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = evaluate()
        best = min(best, time.perf_counter() - t0)
    return float(best), out


Predictor = Callable[[FloatArray], FloatArray]


def _epls(x: FloatArray, f: FloatArray) -> dict[str, tuple[Predictor, float]]:
    """Each EPLS formulation fitted to (x, f): its force function and the fit time [s]."""
    models: dict[str, tuple[Predictor, float]] = {}
    for name in EPLS_NAMES:
        t0 = time.perf_counter()
        model = fit_epls(x, f, name).build()  # type: ignore[arg-type]
        models[name] = (model.force, time.perf_counter() - t0)
    return models


def _nn_force(spring: NeuralSpring, dt: float, x: FloatArray) -> FloatArray:
    return spring.force(x, dt)


def _networks(
    x: FloatArray, f: FloatArray, dt: float, train_samples: int, iterations: int
) -> dict[str, tuple[Predictor, float]]:
    """Each network trained on decimated (x, f): its force function and the training time."""
    step = max(1, x.size // train_samples)
    models: dict[str, tuple[Predictor, float]] = {}
    for name, inputs in NN_INPUTS.items():
        t0 = time.perf_counter()
        spring = train_neural_spring(
            x[::step], f[::step], inputs=inputs, dt=dt * step, max_nfev=iterations
        )
        models[name] = (partial(_nn_force, spring, dt), time.perf_counter() - t0)
    return models


def compare_run(
    run: str | Path | RunData,
    *,
    step: int | None = None,
    noise_floor: float = 25.0,
    level: float = 10.0,
    train_samples: int = 3000,
    train_iterations: int = 200,
    repeats: int = 5,
    progress: Progress | None = None,
) -> Comparison:
    """Fit, train, evaluate and time every model on a run's signal data.

    Parameters
    ----------
    run : path or RunData
        Run directory, HDF5 run file, or a run read by :func:`load_run`.
    step : int, optional
        Use only this step (default: the signal steps).
    noise_floor, level : float
        m%RE noise floor [N] (25 N, as Kat (2012) ch. 5) and m%REs level [%].
    train_samples, train_iterations : int
        The networks train on about ``train_samples`` evenly decimated samples, with at most
        ``train_iterations`` Levenberg-Marquardt residual evaluations (keeps the command short).
    repeats : int
        Timed evaluations per model; the fastest counts.
    """
    data = run if isinstance(run, RunData) else load_run(run)
    rows = signal_window(data, step)
    x, f = data.x[rows], data.force[rows]
    dt = 1.0 / data.sample_rate
    say = progress or (lambda _msg: None)
    say(f"fitting {', '.join(EPLS_NAMES)} to {rows.size} samples")
    models = _epls(x, f)
    say(f"training {', '.join(NN_INPUTS)} on {min(rows.size, train_samples)} samples")
    models.update(_networks(x, f, dt, train_samples, train_iterations))
    say(f"evaluating and timing {len(models)} models")
    scores, predictions = [], {}
    for name, (predict, build) in models.items():
        seconds, predicted = _best_time(partial(predict, x), repeats)
        predictions[name] = predicted
        rms = float(np.sqrt(np.mean((predicted - f) ** 2)))
        metrics = mt.all_metrics(f, predicted, noise_floor, level)
        scores.append(ModelScore(name, metrics, rms, seconds, x.size, build))
    held = _held_out(data, noise_floor, level, train_samples, train_iterations, say)
    return Comparison(
        data,
        rows,
        tuple(scores),
        noise_floor,
        level,
        train_samples,
        train_iterations,
        predictions,
        held if step is None else (),
    )


def _held_out(
    data: RunData,
    noise_floor: float,
    level: float,
    train_samples: int,
    train_iterations: int,
    say: Progress,
) -> tuple[tuple[str, str, ModelScore], ...]:
    """Fit and train on the first signal step, score on every other signal step."""
    steps = data.signal_steps
    if len(steps) < 2:
        return ()
    first = steps[0]
    rows = signal_window(data, first.index)
    x, f = data.x[rows], data.force[rows]
    label = f"{first.index} {first.name}"
    say(f"held out: fitting and training on step {label} alone")
    models = _epls(x, f)
    models.update(_networks(x, f, 1.0 / data.sample_rate, train_samples, train_iterations))
    out = []
    for s in steps[1:]:
        vrows = signal_window(data, s.index)
        xv, fv = data.x[vrows], data.force[vrows]
        for name, (predict, build) in models.items():
            predicted = predict(xv)
            rms = float(np.sqrt(np.mean((predicted - fv) ** 2)))
            metrics = mt.all_metrics(fv, predicted, noise_floor, level)
            score = ModelScore(name, metrics, rms, np.nan, xv.size, build)
            out.append((label, f"{s.index} {s.name}", score))
    return tuple(out)


def score_row(s: ModelScore) -> list[object]:
    """One row of the comparison table (:data:`COMPARE_HEADERS`)."""
    m = s.metrics
    row: list[object] = [s.name]
    row += [f"{m[k]:.3f}" for k in COMPARISON_KEYS]
    row.append(f"{m['mre_mean']:.3g} ({m['mre_p_mean']:.3g})")
    row.append(f"{m['mre_level']:g}% ({m['mre_p_level']:.3g})")
    row += [f"{s.rms:.4g}", f"{s.seconds * 1e3:.3g}", f"{s.samples_per_second:.3g}"]
    row.append(f"{s.build_seconds:.3g}")
    return row


def comparison_table(c: Comparison) -> str:
    """The Markdown table of every model and metric, with the speed columns."""
    return table(COMPARE_HEADERS, [score_row(s) for s in c.scores])


HELD_OUT_HEADERS = (METRIC_HEADERS[0], "trained on", "validated on", *METRIC_HEADERS[1:], "rms [N]")


def held_out_table(c: Comparison) -> str:
    """Scores of the models fitted to the first signal step on each other signal step."""
    rows = []
    for trained, validated, s in c.held_out:
        row = score_row(s)[: 1 + len(COMPARISON_KEYS) + 2]
        rows.append([row[0], trained, validated, *row[1:], f"{s.rms:.4g}"])
    return table(HELD_OUT_HEADERS, rows)


def comparison_markdown(c: Comparison) -> str:
    """Title, the table and what it was measured on."""
    slowest_epls = max((s for s in c.scores if s.name in EPLS_NAMES), key=lambda s: s.seconds)
    fastest_nn = min((s for s in c.scores if s.name in NN_INPUTS), key=lambda s: s.seconds)
    ratio = fastest_nn.seconds / slowest_epls.seconds
    return "\n".join(
        [
            f"# Model comparison: run {c.run.run_id}",
            "",
            f"{c.rows.size} samples of {c.run.path} (measured: actuator force against "
            f"displacement), evaluated in one process.",
            "",
            comparison_table(c),
            "",
            f"m%RE at threshold 100 %, noise floor {c.noise_floor:g} N, m%REs at {c.level:g} %. "
            "Networks n-15-1 (2 velocity, 4 play inputs) trained on about "
            f"{c.train_samples} decimated samples, at most {c.train_iterations} LM "
            "evaluations; eval: best of the timed whole-record "
            "evaluations (network features included).",
            f"The slowest EPLS ({slowest_epls.name}) is {ratio:.3g} x as fast as the fastest "
            f"network ({fastest_nn.name}) (Kat (2012) found its NN 3 x faster than its EPLS).",
            "",
            *_held_out_section(c),
        ]
    )


def _held_out_section(c: Comparison) -> list[str]:
    if not c.held_out:
        return ["The run has one signal step: no held-out validation (the table above scores "
                "every model on the data it was fitted to).", ""]  # fmt: skip
    return [
        "## Validated on held-out signals",
        "",
        "Every model fitted or trained on the first signal step alone, then predicting the "
        "others from their displacement (Kat (2012) validated so; the table above scores the "
        "models on the data they were fitted to).",
        "",
        held_out_table(c),
        "",
    ]


def write_comparison(c: Comparison, out: str | Path | None = None, force: bool = False) -> Path:
    """Write ``compare.md`` (numbered if it exists) into ``out`` or ``<run>/analysis``."""
    directory = Path(out) if out is not None else c.run.analysis_dir
    stem = free_stem(directory, "compare", (".md",), force)
    return write_text(directory / f"{stem}.md", comparison_markdown(c), force)
