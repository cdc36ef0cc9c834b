"""``rigdaq characterise``: a small programme on the virtual rig, resumed, with its report.

The programme here is two runs (the short modified signal 1 to fit, the 0.5 Hz sine to
validate), so the test records about 72 s of rig time; the shipped short programme is the same
code with four runs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
from collections.abc import Sequence
from pathlib import Path

import pytest
import yaml

from rigdaq.characterise.programme import PROGRAMME_DIR, load_programme
from rigdaq.commands import characterise
from rigdaq.config import load_rig
from rigdaq.errors import ConfigError, RigdaqError
from rigdaq.sequence.plan import build_plan, check_plan

ROOT = Path(__file__).resolve().parents[2]
RIGS = {
    ("multi-leaf", "spring-only"): "multileaf-spring-only.yaml",
    ("multi-leaf", "in-service"): "multileaf-in-service.yaml",
    ("parabolic", "spring-only"): "parabolic-spring-only.yaml",
    ("parabolic", "in-service"): "parabolic-in-service.yaml",
}


def _programme(tmp: Path) -> Path:
    runs = PROGRAMME_DIR / "runs"
    text = f"""\
rigdaq: programme/1
name: test-programme
spring: multi-leaf
setup: spring-only
shortened: true
training: [1m-short]
runs:
  - {{name: 1m-short, sequence: {runs / "signal-1m-short.yaml"}}}
  - {{name: sine-0.5, sequence: {runs / "sine-0.5.yaml"}}}
  - {{name: 3-short, sequence: {runs / "signal-3-short.yaml"}, position: Pos3}}
"""
    path = tmp / "programme.yaml"
    path.write_text(text)
    return path


def call(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="rigdaq")
    characterise.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["characterise", *argv])
    return int(args.func(args))


@pytest.mark.parametrize("path", sorted(PROGRAMME_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_programmes_fit_their_rigs(path: Path) -> None:
    programme = load_programme(path)
    rig = load_rig(ROOT / "rigs" / RIGS[(programme.spring, programme.setup)])
    for run in programme.runs:
        check_plan(build_plan(run.sequence, rig.can.setpoint.rate), rig.limits)
    assert set(programme.training) <= {r.name for r in programme.runs}


@pytest.fixture(scope="module")
def programme_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    base = tmp_path_factory.mktemp("characterise")
    out = base / "out"
    rig = str(ROOT / "rigs" / "multileaf-spring-only-stickslip.yaml")
    argv = ["multi-leaf", "--rig", rig, "--virtual", "--programme", str(_programme(base))]
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert call([*argv, "--out", str(out)]) == 0
    return out, _programme(base), buffer.getvalue()


def test_programme_recorded_fitted_validated_and_reported(
    programme_run: tuple[Path, Path, str],
) -> None:
    out, _, printed = programme_run
    manifest = yaml.safe_load((out / "runs.yaml").read_text())
    assert set(manifest) == {"Normal/1m-short", "Normal/sine-0.5"}  # Pos3 waits
    assert "still to record: Pos3/3-short; move the hangers to Pos3 (front 490 mm" in printed
    # the virtual spring is a stick-slip stack, not an EPLS: every EPLS fit says so
    for model in ("elastic-linear", "elastic-nonlinear", "smooth"):
        assert f"Normal {model} on 1m-short: WARNING model-error" in printed
    report = (out / "report" / "report.md").read_text()
    assert "**Shortened programme**" in report
    assert "| Normal/1m-short |" in report and "stick-slip" in report
    assert "### Validation of the models trained on 1m-short" in report
    assert "| nn-play | sine-0.5 |" in report and "| elastic-nonlinear | sine-0.5 |" in report
    assert "spread across signals (1 sd)" in report
    data = yaml.safe_load((out / "report" / "characterise.yaml").read_text())
    normal = data["positions"]["Normal"]
    held_out = [v for v in normal["validations"] if v["validated_on"] == "sine-0.5"]
    assert {v["model"] for v in held_out} == {
        "elastic-linear", "elastic-nonlinear", "smooth", "nn-velocity", "nn-play",
    }  # fmt: skip
    for v in held_out:
        assert 0.0 < v["metrics"]["sg_comprehensive"] < 50.0
        assert v["rms"] > 0.0
    plots = sorted(p.name for p in (out / "report" / "plots").glob("*.png"))
    assert plots == [
        "Normal-fd-1m-short-on-sine-0.5.png",
        "Normal-time-1m-short-on-sine-0.5.png",
    ]
    assert all((out / "report" / "plots" / p).stat().st_size > 10_000 for p in plots)


def test_rerun_repeats_no_run_and_writes_a_new_report(
    programme_run: tuple[Path, Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    out, programme, _ = programme_run
    before = sorted(p.name for p in (out / "runs").iterdir())
    rig = str(ROOT / "rigs" / "multileaf-spring-only-stickslip.yaml")
    argv = ["multi-leaf", "--rig", rig, "--virtual", "--programme", str(programme)]
    assert call([*argv, "--out", str(out), "--no-networks"]) == 0
    err = capsys.readouterr().err
    assert "Normal/1m-short: recorded already" in err and "recording" not in err
    assert sorted(p.name for p in (out / "runs").iterdir()) == before
    assert (out / "report-1" / "report.md").is_file()  # the first report is kept


def test_refusals(tmp_path: Path) -> None:
    rig = str(ROOT / "rigs" / "multileaf-spring-only.yaml")
    with pytest.raises(ConfigError, match="parabolic"):
        call(["parabolic", "--rig", rig, "--virtual"])
    programme = _programme(tmp_path)
    argv = ["multi-leaf", "--rig", rig, "--programme", str(programme), "--analyse-only"]
    with pytest.raises(RigdaqError, match="no recorded training run 1m-short"):
        call([*argv, "--out", str(tmp_path / "empty")])


@pytest.mark.parametrize(
    "change, fragment",
    [
        ("training: [1m-short]", "training: [nope]"),
        ("training: [1m-short]", "training: []"),
        ("position: Pos3", "position: Pos9"),
        ("rigdaq: programme/1", "rigdaq: programme/0"),
    ],
)
def test_programme_refusals_name_the_file_and_key(
    tmp_path: Path, change: str, fragment: str
) -> None:
    path = _programme(tmp_path)
    path.write_text(path.read_text().replace(change, fragment))
    with pytest.raises(ConfigError) as err:
        load_programme(path)
    key = fragment.split(":")[0]
    assert "programme.yaml" in str(err.value) and key in str(err.value)


def test_operator_without_stdin_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """On a real rig the command waits for the operator; with stdin closed it stops cleanly."""
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    args = argparse.Namespace(virtual=False, yes=False)
    with pytest.raises(RigdaqError, match="--yes"):
        characterise._prompt(args)("hangers at Normal")


def test_analyse_only_reports_what_is_missing(
    programme_run: tuple[Path, Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only the training run listed: the sine waits, the report covers what is there."""
    out, programme, _ = programme_run
    partial = tmp_path / "partial"
    partial.mkdir()
    manifest = yaml.safe_load((out / "runs.yaml").read_text())
    first = (out / "runs" / manifest["Normal/1m-short"]).resolve()
    (partial / "runs.yaml").write_text(yaml.safe_dump({"Normal/1m-short": str(first)}))
    rig = str(ROOT / "rigs" / "multileaf-spring-only-stickslip.yaml")
    argv = ["multi-leaf", "--rig", rig, "--programme", str(programme), "--analyse-only"]
    assert call([*argv, "--out", str(partial), "--no-networks"]) == 0
    printed = capsys.readouterr().out
    assert "still to record: Normal/sine-0.5, Pos3/3-short; move the hangers to Pos3" in printed
    assert not (partial / "runs").exists()  # nothing recorded
    assert (
        "Not recorded yet: Normal/sine-0.5, Pos3/3-short."
        in (partial / "report" / "report.md").read_text()
    )
