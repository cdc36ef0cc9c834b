"""Golden text of the CLI: every command's ``--help`` and the typical outputs of the commands
whose output depends only on shipped files.

The golden files are in ``tests/cli/golden/``. After an intended change of a command's text,
rewrite them with ``RIGDAQ_UPDATE_GOLDEN=1 pytest tests/cli`` and review the diff; a command
added to ``COMMANDS`` needs its ``help-<name>.txt`` made the same way.
"""

import argparse
import os
import re
from pathlib import Path

import pytest

from rigdaq.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("RIGDAQ_UPDATE_GOLDEN") == "1"


def command_names() -> list[str]:
    """The subcommands as the parser names them (a module's name may differ: importlog)."""
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return list(sub.choices)


#: Help pages: each command, and each action of a command that has actions.
PAGES = [(c,) for c in command_names()] + [("signals", a) for a in ("list", "plot", "export")]


def matches_golden(name: str, text: str) -> None:
    path = GOLDEN / name
    if UPDATE:
        path.write_text(text, encoding="utf-8")
    assert path.is_file(), f"no golden file {path}: create it with RIGDAQ_UPDATE_GOLDEN=1"
    assert text == path.read_text(encoding="utf-8")


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(autouse=True)
def fixed_width(monkeypatch: pytest.MonkeyPatch) -> None:
    """argparse wraps help to the terminal width: make it the same everywhere."""
    monkeypatch.setenv("COLUMNS", "100")
    monkeypatch.chdir(ROOT)


def test_top_level_help(capsys):
    code, out, _ = run_cli(["--help"], capsys)
    assert code == 0
    matches_golden("help.txt", out)


@pytest.mark.parametrize("page", PAGES, ids="-".join)
def test_command_help(page, capsys):
    code, out, _ = run_cli([*page, "--help"], capsys)
    assert code == 0
    matches_golden(f"help-{'-'.join(page)}.txt", out)


def test_stiffness_of_the_shipped_spring(capsys):
    code, out, _ = run_cli(["stiffness", "springs/multileaf.yaml"], capsys)
    assert code == 0
    matches_golden("stiffness-multileaf.txt", out)


def test_signals_list_of_the_shipped_library(capsys):
    code, out, _ = run_cli(["signals", "list"], capsys)
    assert code == 0
    matches_golden("signals-list.txt", out)


def test_check_of_the_shipped_rig(capsys):
    code, out, _ = run_cli(["check", "rigs/multileaf-spring-only.yaml"], capsys)
    assert code == 0
    # the rig file's hash changes with every edit of the file, the rest must not
    matches_golden("check-multileaf.txt", re.sub(r"sha256:[0-9a-f]+", "sha256:HASH", out))


def test_user_error_text(capsys):
    code, out, err = run_cli(["check", "rigs/no-such-rig.yaml"], capsys)
    assert code == 2 and out == ""
    matches_golden("check-missing.txt", err)
