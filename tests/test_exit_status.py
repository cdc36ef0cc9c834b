"""The exit-status contract of every command: 0 done, 1 aborted run, 2 refused input, 3 data
lost (the damaged-recording cases of 3 are in tests/record/test_damage.py)."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import pytest

from rigdaq.cli import COMMANDS, build_parser, main

ROOT = Path(__file__).resolve().parents[1]
RIG = str(ROOT / "rigs" / "multileaf-spring-only.yaml")

REFUSED = {
    "calibrate": ["L4", "--rig", "{missing}", "--virtual"],
    "catalog": ["rebuild", "{file}"],
    "characterise": ["multi-leaf", "--rig", "{missing}", "--virtual"],
    "check": ["{missing}"],
    "compare": ["{missing}"],
    "emulate": ["{missing}", "--duration", "1"],
    "export": ["{missing}", "--format", "csv"],
    "import": ["{missing}", "--rig", RIG],
    "fit": ["{missing}"],
    "info": ["{missing}"],
    "ls": ["{file}"],
    "monitor": ["{missing}", "--virtual"],
    "process": ["{missing}"],
    "recover": ["{missing}"],
    "report": ["{missing}"],
    "run": [str(ROOT / "rigs/sequences/demo.yaml"), "--rig", "{missing}", "--virtual"],
    "signals": ["plot", "bogus", "--out", "{missing}.png"],
    "stiffness": ["{missing}"],
}


def test_every_command_is_in_the_contract() -> None:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert set(REFUSED) == set(sub.choices) and len(sub.choices) == len(COMMANDS)


@pytest.mark.parametrize("command", sorted(REFUSED))
def test_refused_input_exits_2_with_one_line(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    afile = tmp_path / "a-file"
    afile.write_text("x")
    args = [a.format(missing=tmp_path / "missing", file=afile) for a in REFUSED[command]]
    assert main([command, *args]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"rigdaq {command}: error:")


def test_done_exits_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", RIG]) == 0
    assert main(["ls", str(tmp_path)]) == 0
    assert main(["signals", "list"]) == 0
    assert main(["stiffness", str(ROOT / "springs" / "multileaf.yaml")]) == 0


def test_aborted_run_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = tmp_path / "rigs" / "tight.yaml"
    shutil.copytree(ROOT / "rigs", rig.parent)
    shutil.copytree(ROOT / "calibration", tmp_path / "calibration")
    rig.write_text(Path(RIG).read_text().replace("cell_force: 5000 kgf", "cell_force: 300 N"))
    seq = str(ROOT / "rigs" / "sequences" / "demo.yaml")
    out = tmp_path / "recordings"
    assert main(["run", seq, "--rig", str(rig), "--virtual", "--out", str(out)]) == 1
    assert "abort" in capsys.readouterr().out
    (run,) = [p for p in out.iterdir() if p.is_dir()]  # beside it: the run catalog
    assert main(["info", str(run)]) == 0  # an aborted run is recorded whole


def test_ls_lists_an_unreadable_run_beside_the_others(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "20261215-000000-000000"
    bad.mkdir()
    (bad / "run.mcap").write_bytes(b"not an mcap file")
    assert main(["ls", str(tmp_path)]) == 0
    assert "unreadable" in capsys.readouterr().out
