"""The CLI frame and ``rigdaq check``: summaries, one-line errors with exit 2."""

import subprocess
import sys
from pathlib import Path

import pytest

from rigdaq import __version__
from rigdaq.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"rigdaq {__version__}"


@pytest.mark.parametrize(
    "rig",
    sorted(p for p in (ROOT / "rigs").glob("*.yaml") if "rigdaq: rig/1" in p.read_text()),
    ids=lambda p: p.stem,
)
def test_check_prints_summary(rig, capsys):
    assert main(["check", str(rig)]) == 0
    out = capsys.readouterr().out
    assert "front 6clc: det(A) 1.3365e-03 m^3, cond(A) 27.3" in out
    assert "  Z3   L13          211.35       94.870      20.0508  measured" in out
    assert "  X1   L1           207.09      100.000      20.7090  nominal" in out
    assert out.strip().endswith("ok")


def test_user_error_is_one_line_exit_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "rigdaq.cli", "check", str(tmp_path / "missing.yaml")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1
    assert "missing.yaml" in proc.stderr


def test_check_reports_bus_load(capsys):
    assert main(["check", str(ROOT / "rigs" / "multileaf-spring-only.yaml")]) == 0
    # (6 bridge + 1 actuator + 1 setpoint) x 500 Hz x 135 bits = 540 kbit/s
    assert "load 4000 frames/s, worst case 54.0 % (limit 80 %)" in capsys.readouterr().out


def test_check_refuses_bus_above_80_percent(tmp_path, capsys):
    import shutil

    shutil.copytree(ROOT / "rigs", tmp_path / "rigs")
    shutil.copytree(ROOT / "calibration", tmp_path / "calibration")
    rig = tmp_path / "rigs" / "multileaf-spring-only.yaml"
    rig.write_text(rig.read_text().replace("bitrate: 1 Mbit/s", "bitrate: 500 kbit/s"))
    assert main(["check", str(rig)]) == 2
    err = capsys.readouterr().err
    assert "bus load above 80 %" in err and "108.0 %" in err


def test_a_closed_pipe_ends_quietly():
    """``rigdaq signals list | true``: the reader left before the first line; no traceback."""
    cmd = [sys.executable, "-m", "rigdaq.cli", "signals", "list"]
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT) as proc:
        assert proc.stdout is not None and proc.stderr is not None
        proc.stdout.close()  # long before the interpreter has started and printed
        err = proc.stderr.read().decode()
        code = proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert code in (0, 141), code
