"""``rigdaq fit`` output: the status line and the named warnings, on a virtual-rig recording."""

from __future__ import annotations

from pathlib import Path

import yaml

from rigdaq.report.fit_report import fit_run, fit_text, fit_yaml, sigma_text


def test_own_model_fits_clean_and_another_warns_model_error(run_dir: Path) -> None:
    """The virtual spring is elastic-nonlinear: its own formulation fits to the noise, the
    elastic-linear one cannot follow the transition and says so."""
    own = fit_run(run_dir, "elastic-nonlinear")
    text = fit_text(own)
    assert "status: converged after" in text and "no warnings" in text
    other = fit_run(run_dir, "elastic-linear")
    text = fit_text(other)
    assert "WARNING model-error: rms residual" in text
    data = yaml.safe_load(yaml.safe_dump(fit_yaml(other)))
    assert [w["cause"] for w in data["warnings"]] == list(other.fit.causes)
    assert data["status"]["converged"] is True and data["status"]["iterations"] > 0


def test_sigma_text_names_undetermined_and_pinned() -> None:
    assert sigma_text(float("inf")) == "inf (undetermined)"
    assert sigma_text(float("nan")) == "nan (pinned)"
    assert sigma_text(12.345) == "12.3"
    assert sigma_text(12.345, undetermined=True) == "12.3 (undetermined)"
    assert sigma_text(float("inf"), undetermined=True) == "inf (undetermined)"
