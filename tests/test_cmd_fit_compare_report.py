"""``rigdaq fit``, ``rigdaq compare`` and ``rigdaq report`` on a virtual-rig recording."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import pytest
import yaml

from rigdaq.commands import compare, fit, report
from rigdaq.errors import RecordingError

from .report.conftest import record_once


@pytest.fixture(scope="session")
def cmd_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The session's recording: the one tests/report/test_run_report.py makes, if it did."""
    return record_once(tmp_path_factory.getbasetemp() / "report-run", "rigdaq-test-cmd-reports")


def call(module: object, name: str, argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="rigdaq")
    module.register(parser.add_subparsers(dest="command"))  # type: ignore[attr-defined]
    args = parser.parse_args([name, *argv])
    return int(args.func(args))


def test_fit_prints_parameters_beside_truth_and_writes_files(
    cmd_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert call(fit, "fit", [str(cmd_run)]) == 0
    out, err = capsys.readouterr()
    assert "elastic-nonlinear fit of run" in out
    assert "| kL [N/m] |" in out and "1.56e+06" in out  # the virtual spring's kL
    assert "fitting elastic-nonlinear" in err  # progress on stderr
    written = cmd_run / "analysis" / "fit-elastic-nonlinear.yaml"
    data = yaml.safe_load(written.read_text())
    assert abs(data["parameters"]["k"]["value"] / 4.5e6 - 1) < 0.02
    assert "bootstrap over branches: 100/100 refits" in err
    assert data["uncertainty"]["bootstrap_rounds"] == 100
    for p in data["parameters"].values():
        assert p["sigma_bootstrap"] > 0 and p["sigma"] > 0
    assert "1 sigma (bootstrap)" in out
    assert (cmd_run / "analysis" / "fit-elastic-nonlinear.md").is_file()
    linear = [str(cmd_run / "run.h5"), "--model", "elastic-linear", "--bootstrap", "0"]
    assert call(fit, "fit", linear) == 0
    assert call(fit, "fit", linear) == 0
    assert "fit-elastic-linear-1.yaml" in capsys.readouterr().out
    data = yaml.safe_load((cmd_run / "analysis" / "fit-elastic-linear-1.yaml").read_text())
    assert data["uncertainty"]["bootstrap_rounds"] == 0
    assert "sigma_bootstrap" not in data["parameters"]["k"]


def test_fit_of_a_directory_without_run_file_names_process(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match=r"rigdaq process"):
        call(fit, "fit", [str(tmp_path)])


def test_compare_prints_and_writes_the_table(
    cmd_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(cmd_run), "--out", str(tmp_path), "--train-samples", "1000"]
    assert call(compare, "compare", [*argv, "--train-iterations", "60"]) == 0
    out = capsys.readouterr().out
    for name in ("elastic-linear", "elastic-nonlinear", "smooth", "nn-velocity", "nn-play"):
        assert f"| {name} |" in out
    assert "samples/s" in out
    assert (tmp_path / "compare.md").read_text().strip() in out


def test_report_writes_figures_and_summary(
    cmd_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert call(report, "report", [str(cmd_run), "--model", "smooth"]) == 0
    summary = cmd_run / "analysis" / "report" / "report.md"
    assert summary.is_file() and "## EPLS fit (smooth)" in summary.read_text()
    pngs = sorted((cmd_run / "analysis" / "report").glob("*.png"))
    assert len(pngs) == 7 and all(p.read_bytes()[:4] == b"\x89PNG" for p in pngs)
    assert call(report, "report", [str(cmd_run)]) == 0  # a second report: a new directory
    assert (cmd_run / "analysis" / "report-1" / "report.md").is_file()
    assert str(summary) in capsys.readouterr().out
