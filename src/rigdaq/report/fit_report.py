"""EPLS fit of a recorded run: parameters with uncertainty, metrics, truth, YAML and a report.

:func:`fit_run` fits one EPLS formulation (:func:`rigdaq.analysis.fit.fit_epls`) to the
measured spring force (the actuator load cell) against displacement over the run's signal
steps; :func:`write_fit` writes ``fit-<model>.yaml`` and ``fit-<model>.md`` into the run's
``analysis/`` directory (numbered names rather than replacing earlier fits).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from rigdaq.analysis.fit import FitResult, fit_epls
from rigdaq.config.truth import SpringTruth
from rigdaq.report.markdown import table
from rigdaq.report.outputs import Progress, free_stem, write_text
from rigdaq.report.run_data import RunData, load_run, signal_window

__all__ = [
    "METRIC_LABELS",
    "RunFit",
    "fit_markdown",
    "fit_run",
    "fit_text",
    "fit_yaml",
    "write_fit",
]

METRIC_LABELS = {
    "sg_magnitude": "S&G M",
    "sg_phase": "S&G P",
    "sg_comprehensive": "S&G C",
    "russell_magnitude": "Russell M",
    "russell_phase": "Russell P",
    "russell_comprehensive": "Russell C",
    "mre_mean": "m%REm",
    "mre_p_mean": "m%REm P",
    "mre_level": "m%REs level",
    "mre_p_level": "m%REs P",
}
"""Keys of ``FitResult.metrics`` (Kat (2012) ch. 5), in percent, with their table labels."""

UNITS = {"k": "N/m", "kL": "N/m", "kUL": "N/m", "fy": "-"}


@dataclass(frozen=True)
class RunFit:
    """A fit of one run: the run, the rows fitted, the fit and the truth it can be checked with."""

    run: RunData
    rows: NDArray[np.intp]
    fit: FitResult
    step: int | None

    @property
    def truth(self) -> dict[str, float]:
        """The virtual spring's EPLS parameters (empty on a real rig, without a truth file, or
        when the virtual spring is not an EPLS: then the fit has no true parameters)."""
        s = self.run.truth
        if not isinstance(s, SpringTruth):
            return {}
        values = {"k": s.k, "kL": s.kL, "kUL": s.kUL}
        if s.fy is not None:
            values["fy"] = s.fy
        return values

    def predicted(self) -> NDArray[np.float64]:
        """The fitted model's force over the fitted rows."""
        return self.fit.build().force(self.run.x[self.rows])

    @property
    def steps_used(self) -> list[str]:
        """``"index name"`` of the steps the fitted rows span."""
        lo, hi = int(self.rows[0]), int(self.rows[-1])
        return [f"{s.index} {s.name}" for s in self.run.steps if s.start <= hi and s.stop > lo]


def fit_run(
    run: str | Path | RunData,
    model: str = "elastic-nonlinear",
    *,
    step: int | None = None,
    truth: str | Path | None = None,
    noise_floor: float = 25.0,
    bootstrap: int = 0,
    seed: int = 0,
    progress: Progress | None = None,
) -> RunFit:
    """Fit an EPLS model to a run's signal steps (or one step).

    Parameters
    ----------
    run : path or RunData
        Run directory, HDF5 run file, or a run already read by :func:`load_run`.
    model : {"elastic-nonlinear", "elastic-linear", "smooth"}
        EPLS formulation (Kat (2012) Tables 3.1, 3.3; the smooth one of Ch 6).
    step : int, optional
        Fit only this step of the run's step table.
    truth : path, optional
        Simulation truth file; default the one the run's rig names (virtual rig only).
    noise_floor : float
        Measured |F| [N] below this is set to 0 for m%RE (25 N as the thesis, Ch 5).
    bootstrap, seed : int
        Bootstrap refits over branches for a second uncertainty (0: none), and their seed
        (:func:`rigdaq.analysis.fit.fit_epls`).
    """
    data = run if isinstance(run, RunData) else load_run(run, truth)
    rows = signal_window(data, step)
    if progress:
        progress(f"fitting {model} to {rows.size} samples of {data.path}")

    def rounds(done: int, total: int) -> None:
        if progress and (done % max(total // 5, 1) == 0 or done == total):
            progress(f"bootstrap over branches: {done}/{total} refits")

    result = fit_epls(
        data.x[rows],
        data.force[rows],
        model,  # type: ignore[arg-type]
        noise_floor=noise_floor,
        bootstrap=bootstrap,
        seed=seed,
        progress=rounds,
    )
    return RunFit(data, rows, result, step)


def sigma_text(sd: float, undetermined: bool = False) -> str:
    """A one-sigma value as printed: ``inf (undetermined)``, ``nan (pinned)`` or the number,
    marked ``(undetermined)`` where the fit says so of a finite one (too large a sigma, no loop:
    :func:`rigdaq.analysis.fit_status.undetermined_reasons`)."""
    if np.isinf(sd):
        return "inf (undetermined)"
    if np.isnan(sd):
        return "nan (pinned)"
    return f"{sd:.3g} (undetermined)" if undetermined else f"{sd:.3g}"


def status_lines(r: FitResult) -> list[str]:
    """The fit's status and every warning, one line each (``rigdaq fit`` prints them)."""
    s = r.status
    lines = [
        f"status: {'converged' if s.converged else 'NOT converged'} after {s.iterations} "
        f"evaluations ({s.starts} start{'s' if s.starts > 1 else ''}), cost {s.cost:.4g} N^2, "
        f"noise estimate {s.noise:.3g} N, rms / noise {r.rms / max(s.noise, 1e-300):.3g}"
    ]
    if s.pinned:
        lines.append(f"at a bound: {', '.join(s.pinned)}")
    lines += [f"WARNING {w}" for w in r.warnings]
    if not r.warnings:
        lines.append("no warnings")
    return lines


def _relative(value: float, truth: float | None) -> str:
    return "" if truth is None else f"{100.0 * (value - truth) / truth:+.2f} %"


def parameter_rows(f: RunFit) -> list[list[object]]:
    """Table rows: parameter, fitted, one sigma (Jacobian, bootstrap), initial, truth, error."""
    truth = f.truth
    rows: list[list[object]] = []
    for key, value in f.fit.params.items():
        t = truth.get(key)
        loose = key in f.fit.status.undetermined
        rows.append(
            [
                f"{key} [{UNITS.get(key, '')}]",
                f"{value:.6g}",
                sigma_text(f.fit.uncertainty[key], loose),
                sigma_text(f.fit.bootstrap[key], loose) if key in f.fit.bootstrap else "",
                f"{f.fit.initial[key]:.6g}",
                "" if t is None else f"{t:.6g}",
                _relative(value, t),
            ]
        )
    return rows


PARAMETER_HEADERS = (
    "parameter",
    "fitted",
    "1 sigma (Jacobian)",
    "1 sigma (bootstrap)",
    "initial",
    "truth",
    "fit - truth",
)


def metric_line(metrics: dict[str, float]) -> str:
    """Every metric on one line: S&G and Russell M/P/C, m%REm with P, m%REs with P."""
    m = metrics
    return (
        f"S&G M {m['sg_magnitude']:.3f} P {m['sg_phase']:.3f} C {m['sg_comprehensive']:.3f} %; "
        f"Russell M {m['russell_magnitude']:.3f} P {m['russell_phase']:.3f} "
        f"C {m['russell_comprehensive']:.3f} %; "
        f"m%REm = {m['mre_mean']:.3g}% P({m['mre_p_mean']:.3g}%), "
        f"m%REs = {m['mre_level']:g}% P({m['mre_p_level']:.3g}%)"
    )


def fit_text(f: RunFit) -> str:
    """The fit as printed by ``rigdaq fit``: header, parameter table, errors and metrics."""
    r = f.fit
    lines = [
        f"{r.model} fit of run {f.run.run_id} ({f.run.rig_name}): {r.n_samples} samples, "
        f"steps {', '.join(f.steps_used)}",
        "",
        table(PARAMETER_HEADERS, parameter_rows(f)),
        "",
        f"rms error {r.rms:.4g} N, max |error| {r.max_error:.4g} N "
        f"(peak |F| {float(np.max(np.abs(f.run.force[f.rows]))):.4g} N)",
        metric_line(r.metrics),
        *status_lines(r),
    ]
    if f.run.truth is not None:
        note = "" if f.truth else "; not an EPLS, so no true parameters"
        lines.append(f"truth: {f.run.truth_source} ({f.run.truth.model}{note})")
    return "\n".join(lines)


def fit_markdown(f: RunFit) -> str:
    """The fit as a short Markdown report (the same content as :func:`fit_text`)."""
    parts = fit_text(f).split("\n")
    head, body = parts[0], "\n".join(parts[2:])
    body = body.replace("\nrms error", "\n\nrms error").replace("\nS&G M", "\n\nS&G M")
    body = body.replace("\ntruth:", "\n\ntruth:").replace("\nstatus:", "\n\nstatus:")
    return f"# EPLS fit: {f.fit.model}\n\n{head}\n\n{body}\n"


def fit_yaml(f: RunFit) -> dict[str, Any]:
    """The fit as a YAML-ready mapping (schema ``fit/1``)."""
    r = f.fit
    truth = f.truth
    params = {
        k: {
            "value": v,
            "sigma": r.uncertainty[k],
            **({"sigma_bootstrap": r.bootstrap[k]} if k in r.bootstrap else {}),
            "initial": r.initial[k],
            "unit": UNITS.get(k, ""),
            **({"truth": truth[k]} if k in truth else {}),
        }
        for k, v in r.params.items()
    }
    out: dict[str, Any] = {
        "rigdaq": "fit/1",
        "run": f.run.run_id,
        "run_file": str(f.run.path),
        "rig": f.run.rig_name,
        "model": r.model,
        "steps": f.steps_used,
        "samples": r.n_samples,
        "force": "actuator_force vs displacement",
        "parameters": params,
        "rms_error": r.rms,
        "max_error": r.max_error,
        "metrics": {k: v for k, v in r.metrics.items()},
        "metrics_units": "percent; noise floor 25 N for m%RE, m%REs at mre_level",
        "status": {
            "converged": r.status.converged,
            "message": r.status.message,
            "iterations": r.status.iterations,
            "cost": r.status.cost,
            "starts": r.status.starts,
            "noise": r.status.noise,
            "pinned": list(r.status.pinned),
            "undetermined": list(r.status.undetermined),
        },
        "warnings": [{"cause": w.cause, "message": w.message} for w in r.warnings],
        "uncertainty": {
            "sigma": "least-squares Jacobian, s^2 (J^T J)^-1 (a lower bound)",
            "bootstrap_rounds": r.bootstrap_rounds,
            **(
                {"sigma_bootstrap": "refits over branches drawn with replacement"}
                if r.bootstrap_rounds
                else {}
            ),
        },
    }
    if truth:
        out["truth_file"] = f.run.truth_source
    return out


def _float_repr(dumper: yaml.SafeDumper, value: float) -> yaml.Node:
    return dumper.represent_scalar("tag:yaml.org,2002:float", repr(float(value)))


def _dump(data: dict[str, Any]) -> str:
    class Dumper(yaml.SafeDumper):
        pass

    Dumper.add_representer(float, _float_repr)
    return yaml.dump(data, Dumper=Dumper, sort_keys=False)


def write_fit(f: RunFit, out: str | Path | None = None, force: bool = False) -> tuple[Path, Path]:
    """Write ``fit-<model>.yaml`` and ``fit-<model>.md`` (numbered if they exist).

    Parameters
    ----------
    out : path, optional
        Directory (default ``<run dir>/analysis``).
    force : bool
        Replace ``fit-<model>.*`` instead of choosing a new name.
    """
    directory = Path(out) if out is not None else f.run.analysis_dir
    stem = free_stem(directory, f"fit-{f.fit.model}", (".yaml", ".md"), force)
    yaml_path = write_text(directory / f"{stem}.yaml", _dump(fit_yaml(f)), force)
    md_path = write_text(directory / f"{stem}.md", fit_markdown(f), force)
    return yaml_path, md_path
