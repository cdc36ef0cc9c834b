"""The characterisation report: the thesis's tables per hanger position, plots, YAML.

Per position (Kat (2012) Ch 3 Tables 3.x and Ch 5 Tables 5.x in layout): the parameters fitted
to each training signal with their within-fit sigma and the fit's warnings; for each training
signal the validation metrics (S&G, Russell, m%REm, m%REs) of every model on every other run;
the parameter summary with the spread across signals beside the within-fit sigma; and for
every validation a force-displacement and a time-history plot of all models.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rigdaq.characterise.cross_validation import CrossValidation, Validation
from rigdaq.characterise.programme import Programme
from rigdaq.report import plots
from rigdaq.report.fit_report import UNITS, sigma_text
from rigdaq.report.markdown import COMPARISON_KEYS, METRIC_HEADERS, table
from rigdaq.report.outputs import free_stem, write_text
from rigdaq.report.run_data import RunData, signal_window

__all__ = ["CharacteriseReport", "report_markdown", "write_report"]

SIGMA_NOTE = (
    "Value ± one sigma (bootstrap over branches where made, else Jacobian); "
    "`inf (undetermined)`: the data do not determine it; `nan (pinned)`: held at a bound. "
    "Warnings: docs/characterise.md."
)
QUOTE_NOTE = (
    "Quote the larger of the spread across signals and the within-fit sigma: a spread / sigma "
    "well above 1 means the fits of different signals disagree beyond what one fit knows "
    "(model error or a change of the spring)."
)


@dataclass(frozen=True)
class CharacteriseReport:
    """Everything the report shows: the programme, the rig, the runs and the positions' results."""

    programme: Programme
    rig_name: str
    runs: dict[str, RunData]
    results: tuple[CrossValidation, ...]
    waiting: tuple[str, ...]


def _value(fit_value: float, sd: float) -> str:
    return f"{fit_value:.5g} ± {sigma_text(sd)}"


def _parameters(cv: CrossValidation) -> str:
    keys = ("k", "kL", "kUL", "fy")
    rows = []
    for (model, trained), fit in cv.fits.items():
        sd = fit.bootstrap or fit.uncertainty
        cells = [_value(fit.params[k], sd[k]) if k in fit.params else "" for k in keys]
        causes = ", ".join(fit.causes) or "none"
        rows.append([model, trained, *cells, f"{fit.rms:.4g}", causes])
    headers = ("model", "trained on", *(f"{k} [{UNITS[k]}]" for k in keys), "rms [N]", "warnings")
    return table(headers, rows)


def _metric_row(v: Validation) -> list[object]:
    m = v.metrics
    row: list[object] = [v.model, v.validated_on + (" (own data)" if v.own else "")]
    row += [f"{m[k]:.3f}" for k in COMPARISON_KEYS]
    row.append(f"{m['mre_mean']:.3g} ({m['mre_p_mean']:.3g})")
    row.append(f"{m['mre_level']:g}% ({m['mre_p_level']:.3g})")
    row.append(f"{v.rms:.4g}")
    return row


def _validation(cv: CrossValidation, trained: str) -> str:
    rows = [_metric_row(v) for v in cv.validations if v.trained_on == trained]
    headers = (METRIC_HEADERS[0], "validated on", *METRIC_HEADERS[1:], "rms [N]")
    return table(headers, rows)


def _summary(cv: CrossValidation) -> str:
    rows = [
        [
            s.model,
            f"{s.parameter} [{UNITS[s.parameter]}]",
            f"{s.mean:.5g}",
            f"{s.spread:.3g}",
            sigma_text(s.sigma),
            f"{s.ratio:.3g}",
            sigma_text(s.quote),
        ]
        for s in cv.summary
    ]
    headers = (
        "model",
        "parameter",
        "mean over signals",
        "spread across signals (1 sd)",
        "within-fit sigma (largest)",
        "spread / sigma",
        "quote ±",
    )
    return table(headers, rows)


def _plot_name(trained: str, validated: str, kind: str, position: str) -> str:
    return f"{position}-{kind}-{trained}-on-{validated}.png".replace("/", "_")


def report_markdown(r: CharacteriseReport) -> str:
    """The whole report as Markdown."""
    p = r.programme
    head = [
        f"# Characterisation: {p.name}",
        "",
        f"Spring {p.spring}, setup {p.setup}, rig {r.rig_name}; programme {p.path}.",
        "",
    ]
    if p.shortened:
        head += [
            "**Shortened programme**: the signals are shortened versions of the thesis's "
            "(for the virtual rig and the tests); quote a full programme's numbers.",
            "",
        ]
    rows = [
        [key, run.run_id, run.truth.model if run.truth else "", f"{run.t[-1] - run.t[0]:.1f}"]
        for key, run in r.runs.items()
    ]
    head += ["## Runs", "", table(("run", "id", "virtual spring", "duration [s]"), rows), ""]
    if r.waiting:
        head += [f"Not recorded yet: {', '.join(r.waiting)}.", ""]
    for cv in r.results:
        head += [f"## Hanger position {cv.position}", "", "### Parameters per training signal"]
        head += ["", _parameters(cv), ""]
        head += [SIGMA_NOTE, ""]
        for trained in cv.training:
            head += [f"### Validation of the models trained on {trained}", ""]
            head += [_validation(cv, trained), ""]
        head += ["### Parameter summary", "", _summary(cv), ""]
        head += [QUOTE_NOTE, ""]
        plots_here = [
            f"![{v}](plots/{v})"
            for trained in cv.training
            for validated in (*cv.training, *cv.validating)
            if validated != trained
            for v in (
                _plot_name(trained, validated, "fd", cv.position),
                _plot_name(trained, validated, "time", cv.position),
            )
        ]
        head += ["### Plots of every validation", "", *plots_here, ""]
    return "\n".join(head)


def report_yaml(r: CharacteriseReport) -> dict[str, Any]:
    """The numbers of the report as a YAML-ready mapping (schema ``characterise/1``)."""
    out: dict[str, Any] = {
        "rigdaq": "characterise/1",
        "programme": r.programme.name,
        "shortened": r.programme.shortened,
        "rig": r.rig_name,
        "runs": {k: str(v.run_dir) for k, v in r.runs.items()},
        "waiting": list(r.waiting),
        "positions": {},
    }
    for cv in r.results:
        out["positions"][cv.position] = {
            "fits": [
                {
                    "model": model,
                    "trained_on": trained,
                    "parameters": fit.params,
                    "sigma": fit.uncertainty,
                    "sigma_bootstrap": fit.bootstrap,
                    "rms": fit.rms,
                    "converged": fit.status.converged,
                    "warnings": [{"cause": w.cause, "message": w.message} for w in fit.warnings],
                }
                for (model, trained), fit in cv.fits.items()
            ],
            "validations": [
                {
                    "model": v.model,
                    "trained_on": v.trained_on,
                    "validated_on": v.validated_on,
                    "rms": v.rms,
                    "metrics": v.metrics,
                }
                for v in cv.validations
            ],
            "summary": [
                {
                    "model": s.model,
                    "parameter": s.parameter,
                    "values": list(s.values),
                    "mean": s.mean,
                    "spread": s.spread,
                    "sigma": s.sigma,
                    "quote": s.quote,
                }
                for s in cv.summary
            ],
        }
    return out


def _plots(r: CharacteriseReport, cv: CrossValidation, directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    by_pair: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    for v in cv.validations:
        if not v.own:
            by_pair.setdefault((v.trained_on, v.validated_on), {})[v.model] = v.predicted
    for (trained, validated), predictions in by_pair.items():
        run = r.runs[f"{cv.position}/{validated}"]
        rows = signal_window(run)
        title = f"trained on {trained}, validated on {validated} ({cv.position})"
        written.append(
            plots.force_displacement(
                directory / _plot_name(trained, validated, "fd", cv.position),
                run.x[rows],
                run.force[rows],
                predictions,
                title=title,
            )
        )
        written.append(
            plots.time_histories(
                directory / _plot_name(trained, validated, "time", cv.position),
                run.t[rows] - run.t[rows[0]],
                {"measured": run.force[rows], **predictions},
                title=title,
            )
        )
    return written


def _dump(data: dict[str, Any]) -> str:
    class Dumper(yaml.SafeDumper):
        pass

    Dumper.add_representer(
        float, lambda d, v: d.represent_scalar("tag:yaml.org,2002:float", repr(float(v)))
    )
    Dumper.add_representer(
        np.float64, lambda d, v: d.represent_scalar("tag:yaml.org,2002:float", repr(float(v)))
    )
    return yaml.dump(data, Dumper=Dumper, sort_keys=False)


def write_report(r: CharacteriseReport, out: Path) -> tuple[Path, ...]:
    """Write ``OUT/report[-N]/`` (report.md, characterise.yaml, plots/); never replaces one."""
    stem = free_stem(out, "report", ("",))
    directory = out / stem
    md = write_text(directory / "report.md", report_markdown(r))
    data = write_text(directory / "characterise.yaml", _dump(report_yaml(r)))
    images: list[Path] = []
    for cv in r.results:
        images += _plots(r, cv, directory / "plots")
    return (md, data, *images)
