"""Run report: PNG plots of a recorded run and a Markdown summary linking them.

:func:`write_report` fits an EPLS model to the run's signal steps
(:func:`rigdaq.report.fit_report.fit_run`) and writes, into ``<run>/analysis/report/``:
force-displacement with the model and the layered lines, force and displacement histories,
the model error with |%RE|, the six-component loads of both 6clcs against hanger Model 2, the
hanger forces against Models 1 and 2 (Kat (2012) Eq 4.1-4.6), and ``report.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rigdaq.analysis.metrics import relative_error
from rigdaq.analysis.suspension import HangerForces, hanger_forces, six_component_loads
from rigdaq.errors import RecordingError
from rigdaq.report import plots
from rigdaq.report.fit_report import PARAMETER_HEADERS, RunFit, fit_run, metric_line, parameter_rows
from rigdaq.report.markdown import metrics_table, table
from rigdaq.report.outputs import Progress, free_stem, write_text
from rigdaq.report.run_data import RunData, load_run

__all__ = ["FIGURES", "RunReport", "hanger_models", "write_report"]

FloatArray = NDArray[np.float64]

FIGURES = {
    "force_displacement": "force-displacement.png",
    "force": "force-history.png",
    "displacement": "displacement-history.png",
    "error": "error-history.png",
    "loads": "six-component-loads.png",
    "hangers_vertical": "hangers-vertical.png",
    "hangers_longitudinal": "hangers-longitudinal.png",
}
"""Figure key -> PNG file name in the report directory."""


@dataclass(frozen=True)
class RunReport:
    """Where a report went: its directory, ``report.md`` and each PNG by :data:`FIGURES` key."""

    directory: Path
    markdown: Path
    figures: dict[str, Path]
    fit: RunFit


def hanger_models(run: RunData, rows: NDArray[np.intp]) -> tuple[HangerForces, HangerForces]:
    """Model 1 and Model 2 hanger forces from the measured spring force and displacement.

    The actuator force is Fs at the axle seat and the displacement the deflection z (Kat
    (2012) Eq 4.1-4.6, with the rig's hanger spans lf, lr).
    """
    fs, z = run.force[rows], run.x[rows]
    return hanger_forces(fs, run.lf, run.lr), hanger_forces(fs, run.lf, run.lr, z)


def _predicted_loads(run: RunData, model2: HangerForces) -> dict[str, FloatArray]:
    """Model 2 six-component loads at each 6clc centre (Eq A.4); moments need a contact point."""
    out = {}
    for side, fx, fz in (("front", model2.FxF, model2.FzF), ("rear", model2.FxR, model2.FzR)):
        point = run.contact_points.get(side, (0.0, 0.0, 0.0))
        out[side] = six_component_loads(np.zeros_like(fz) if fx is None else fx, fz, point)
    return out


def _hanger_figures(
    run: RunData, rows: NDArray[np.intp], directory: Path, m1: HangerForces, m2: HangerForces
) -> dict[str, Path]:
    t, h = run.t[rows], run.hangers[rows]
    vertical = {
        "FzF measured": h[:, 1],
        "FzF Model 1": m1.FzF,
        "FzR measured": h[:, 3],
        "FzR Model 1": m1.FzR,
    }
    has_fx = m2.FxF is not None and m2.FxR is not None
    longitudinal = {"FxF measured": h[:, 0], "FxR measured": h[:, 2]}
    if has_fx:
        longitudinal |= {"FxF Model 2": np.asarray(m2.FxF), "FxR Model 2": np.asarray(m2.FxR)}
    return {
        "hangers_vertical": plots.time_histories(
            directory / FIGURES["hangers_vertical"], t, vertical,
            title="Vertical hanger forces: 6clc loads vs Model 1 (Eq 4.1, 4.2)",
        ),
        "hangers_longitudinal": plots.time_histories(
            directory / FIGURES["hangers_longitudinal"], t, longitudinal,
            title="Longitudinal hanger forces: 6clc loads vs Model 2 (Eq 4.5, 4.6)",
        ),
    }  # fmt: skip


def _figures(f: RunFit, directory: Path, predicted: FloatArray) -> dict[str, Path]:
    run, rows = f.run, f.rows
    t, x, force = run.t[rows], run.x[rows], run.force[rows]
    name = f.fit.model
    p = f.fit.params
    m1, m2 = hanger_models(run, rows)
    loads = _predicted_loads(run, m2)
    rel = relative_error(force, predicted, noise_floor=25.0)
    out = {
        "force_displacement": plots.force_displacement(
            directory / FIGURES["force_displacement"], x, force, {name: predicted},
            layered=(p["kL"], p["kUL"]), title=f"Force-displacement, {name} fit",
        ),
        "force": plots.time_histories(
            directory / FIGURES["force"], t,
            {"actuator force": force, "6clc spring force": run.loadcell_spring_force[rows],
             name: predicted},
            title="Spring force",
        ),
        "displacement": plots.time_histories(
            directory / FIGURES["displacement"], t, {"displacement": x * 1e3},
            ylabel="displacement [mm]", title="Displacement",
        ),
        "error": plots.error_history(
            directory / FIGURES["error"], t, force, {name: predicted}, {name: rel},
            title=f"{name} error (|%RE| with a 25 N noise floor)",
        ),
        "loads": plots.six_component_loads(
            directory / FIGURES["loads"], t, run.front[rows], run.rear[rows],
            loads["front"], loads["rear"],
            title="Six-component loads: measured (solid) vs hanger Model 2 (dashed)",
        ),
    }  # fmt: skip
    out.update(_hanger_figures(run, rows, directory, m1, m2))
    return out


def _rms(a: FloatArray, b: FloatArray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def hanger_table(run: RunData, rows: NDArray[np.intp]) -> str:
    """RMS difference [N] between the measured hanger forces and Models 1 and 2.

    Model 1 has no longitudinal force, so its FxF and FxR are 0.
    """
    m1, m2 = hanger_models(run, rows)
    h = run.hangers[rows]
    lines = []
    for col, name, one, two in (
        (1, "FzF", m1.FzF, m2.FzF),
        (3, "FzR", m1.FzR, m2.FzR),
        (0, "FxF", None, m2.FxF),
        (2, "FxR", None, m2.FxR),
    ):
        peak = float(np.max(np.abs(h[:, col])))
        r1 = f"{_rms(h[:, col], np.zeros(rows.size) if one is None else one):.4g}"
        r2 = "" if two is None else f"{_rms(h[:, col], np.asarray(two)):.4g}"
        lines.append([name, f"{peak:.4g}", r1, r2])
    return table(("force", "peak measured [N]", "rms vs Model 1 [N]", "rms vs Model 2 [N]"), lines)


def _steps_table(run: RunData) -> str:
    rows = []
    for s in run.steps:
        start = float(run.t[min(s.start, run.t.size - 1)])
        end = float(run.t[max(s.stop - 1, 0)])
        rows.append([s.index, s.name, s.type, s.status, f"{start:.2f}", f"{end:.2f}",
                     s.stop - s.start])  # fmt: skip
    return table(("step", "name", "type", "status", "start [s]", "end [s]", "samples"), rows)


def _health_line(run: RunData) -> str:
    h = run.link_health
    keys = ("frames_lost", "samples_lost", "samples_incomplete", "samples_complete")
    return ", ".join(f"{k.replace('_', ' ')} {h.get(k, '?')}" for k in keys)


def report_markdown(f: RunFit, figures: dict[str, Path], predicted: FloatArray) -> str:
    """The Markdown summary: run, steps, link health, fit, metrics, hanger forces, figures."""
    run, rows = f.run, f.rows
    duration = float(run.t[-1] - run.t[0]) if run.t.size > 1 else 0.0
    others = {f.fit.model: predicted, "6clc spring force": run.loadcell_spring_force[rows]}
    finite = {k: v for k, v in others.items() if np.isfinite(v).all()}
    parts = [
        f"# Run report: {run.run_id}",
        "",
        f"- run file: `{run.path}`",
        f"- rig: {run.rig_name}; hangers {run.hanger_position} "
        f"(lf {run.lf * 1e3:.0f} mm, lr {run.lr * 1e3:.0f} mm)",
        f"- {run.t.size} samples at {run.sample_rate:g} Hz ({duration:.1f} s); analysed "
        f"{rows.size} samples of steps {', '.join(f.steps_used)}",
        "",
        "## Steps",
        "",
        _steps_table(run),
        "",
        "## Link health",
        "",
        _health_line(run),
        "",
        f"## EPLS fit ({f.fit.model})",
        "",
        table(PARAMETER_HEADERS, parameter_rows(f)),
        "",
        f"rms error {f.fit.rms:.4g} N, max |error| {f.fit.max_error:.4g} N. "
        + metric_line(f.fit.metrics),
        "",
        "## Metrics against the actuator force",
        "",
        metrics_table(run.force[rows], finite, noise_floor=25.0),
        "",
        "## Hanger forces (Kat (2012) Eq 4.1-4.6)",
        "",
        hanger_table(run, rows),
        "",
        "## Figures",
        "",
    ]
    parts += [f"![{key}]({path.name})\n" for key, path in figures.items()]
    return "\n".join(parts)


def write_report(
    run: str | Path | RunData,
    *,
    model: str = "elastic-nonlinear",
    step: int | None = None,
    out: str | Path | None = None,
    force: bool = False,
    bootstrap: int = 0,
    progress: Progress | None = None,
) -> RunReport:
    """Fit, plot and summarise a run.

    Parameters
    ----------
    run : path or RunData
        Run directory, HDF5 run file or a run read by :func:`load_run`.
    model : str
        EPLS formulation to fit and overlay.
    step : int, optional
        Analyse only this step (default: the signal steps).
    out : path, optional
        Report directory (default ``<run>/analysis/report``, numbered if it exists).
    force : bool
        Replace the files of an existing report directory.
    bootstrap : int
        Bootstrap refits over branches for the parameters' second uncertainty (0: none).
    """
    data = run if isinstance(run, RunData) else load_run(run)
    say = progress or (lambda _msg: None)
    directory = _directory(data, out, force)
    f = fit_run(data, model, step=step, bootstrap=bootstrap, progress=say)
    _make(directory)
    say(f"plotting {len(FIGURES)} figures into {directory}")
    predicted = f.predicted()
    figures = _figures(f, directory, predicted)
    md = write_text(directory / "report.md", report_markdown(f, figures, predicted), force)
    say(f"wrote {md}")
    return RunReport(directory, md, figures, f)


def _directory(run: RunData, out: str | Path | None, force: bool) -> Path:
    """The report directory, checked before any work (created once the fit succeeded)."""
    if out is not None:
        directory = Path(out)
        if (directory / "report.md").exists() and not force:
            raise RecordingError(f"{directory / 'report.md'} exists: use --force to replace it")
    else:
        name = free_stem(run.analysis_dir, "report", ("",), force)
        directory = run.analysis_dir / name
    return directory


def _make(directory: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f"cannot create {directory}: {exc.strerror}") from exc
