"""``rigdaq calibrate`` end to end on a fast copy of the calibration rig (50 Hz, residual
offset fading in 3 cycles; the same signals and procedure), writing into a tmp calibration/."""

from __future__ import annotations

import argparse
import re
import shutil
from pathlib import Path

import pytest

from rigdaq.commands import calibrate as cmd
from rigdaq.config.calibration import load_calibration
from rigdaq.errors import CalibrationError, ConfigError

from .conftest import ROOT

TABLE_A3 = {
    "L1": 207.09,
    "L2": 192.0,
    "L3": 200.41,
    "L4": 211.54,
    "L5": 211.34,
    "L6": 208.4,
    "L7": 210.0,
    "L8": 211.5,
    "L9": 211.0,
    "L10": 210.4,
    "L12": 211.0,
    "L13": 211.35,
}


@pytest.fixture
def rig_file(tmp_path: Path) -> Path:
    """rigs/calibration.yaml copied beside a private calibration/ and a faster sim."""
    rigs = tmp_path / "rigs"
    (rigs / "sim").mkdir(parents=True)
    shutil.copytree(ROOT / "calibration", tmp_path / "calibration")
    shutil.copy(ROOT / "rigs" / "calibration.dbc", rigs)
    text = (ROOT / "rigs" / "calibration.yaml").read_text()
    text = re.sub(r"sample_rate: 200 Hz", "sample_rate: 50 Hz", text)
    text = text.replace("rate: 200 Hz}", "rate: 50 Hz}")
    (rigs / "calibration.yaml").write_text(text)
    sim = (ROOT / "rigs" / "sim" / "calibration.sim.yaml").read_text()
    (rigs / "sim" / "calibration.sim.yaml").write_text(
        sim.replace("decay_cycles: 14.0", "decay_cycles: 3.0")
    )
    return rigs / "calibration.yaml"


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="rigdaq")
    sub = parser.add_subparsers(dest="command")
    cmd.register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_dry_run_shows_old_and_new(rig_file, tmp_path, capsys) -> None:
    cal = tmp_path / "calibration" / "L4.yaml"
    before = cal.read_bytes()
    assert (
        _run(
            [
                "calibrate",
                "L4",
                "--rig",
                str(rig_file),
                "--virtual",
                "--dry-run",
                "--out",
                str(tmp_path / "rec"),
            ]
        )
        == 0
    )
    out, err = capsys.readouterr()
    assert "L4: E 211.540 GPa ->" in out and "E*A changes by" in out
    assert "not written (dry run)" in out
    assert "step 2/5 shakedown" in err
    assert cal.read_bytes() == before
    assert not (tmp_path / "rec").exists()


def test_writes_record_then_refits_from_the_run(rig_file, tmp_path, capsys) -> None:
    rec = tmp_path / "rec"
    assert _run(["calibrate", "L3", "--rig", str(rig_file), "--virtual", "--out", str(rec)]) == 0
    (run,) = rec.iterdir()
    first = load_calibration(tmp_path / "calibration" / "L3.yaml")
    assert first.youngs_modulus == pytest.approx(200.41e9, rel=2e-3)
    assert len(first.history) == 1
    capsys.readouterr()
    assert _run(["calibrate", "L3", "--rig", str(rig_file), "--from", str(run)]) == 0
    out = capsys.readouterr().out
    again = load_calibration(tmp_path / "calibration" / "L3.yaml")
    assert again.youngs_modulus == first.youngs_modulus
    assert len(again.history) == 2  # the first calibration kept
    assert re.search(r"E\*A changes by [+-]0\.000 %", out)
    assert any(p.name.startswith("refit-") for p in run.iterdir())


@pytest.mark.parametrize(
    ("argv", "error", "message"),
    [
        (["L99", "--virtual"], CalibrationError, "unknown cell 'L99'"),
        (["L4", "--virtual", "--channel", "vcan0"], ConfigError, "the rig's bus only"),
        (["L4", "L5"], ConfigError, "one cell, the one mounted"),
        (["--all"], ConfigError, "one cell, the one mounted"),
        ([], ConfigError, "a cell name"),
        (["L4", "--all", "--virtual"], ConfigError, "no cells together with --all"),
    ],
)
def test_refusals(rig_file, argv, error, message) -> None:
    with pytest.raises(error, match=re.escape(message)):
        _run(["calibrate", *argv, "--rig", str(rig_file)])


def test_six_axis(capsys, tmp_path) -> None:
    m = tmp_path / "m.yaml"
    assert (
        _run(
            [
                "calibrate",
                "--six-axis",
                "front",
                "--virtual",
                "--samples",
                "20",
                "--write-matrix",
                str(m),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "Table A.4" in out and "Mz" in out and m.exists()
    with pytest.raises(ConfigError, match="middle"):
        _run(["calibrate", "--six-axis", "middle", "--virtual"])


@pytest.mark.slow
def test_all_twelve_cells_recover_table_a3(rig_file, tmp_path, capsys) -> None:
    assert (
        _run(
            [
                "calibrate",
                "--all",
                "--virtual",
                "--rig",
                str(rig_file),
                "--cells-rig",
                str(ROOT / "rigs" / "multileaf-spring-only.yaml"),
                "--out",
                str(tmp_path / "rec"),
            ]
        )
        == 0
    )
    for cell, e in TABLE_A3.items():
        rec = load_calibration(tmp_path / "calibration" / f"{cell}.yaml")
        assert rec.youngs_modulus == pytest.approx(e * 1e9, rel=2e-3), cell
    assert "12 cells calibrated" in capsys.readouterr().out
