"""One way to name the recordings directory for every command that takes a selection: the
positional DIR (as ``ls DIR`` takes it) or ``--recordings DIR``, for ``process`` and ``fit`` as
for ``ls``; a run directory given with a selection is refused naming it."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigdaq.cli import main
from rigdaq.commands._catalog import keep
from rigdaq.record.run import RunDir

from .runs import calibration_copy, record_run


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunDir]:
    """A recordings directory of one catalogued run whose calibration has not changed."""
    base = tmp_path_factory.mktemp("lab")
    root = base / "recordings"
    rd = record_run(root, calibration_copy(base / "cal"))
    assert keep(rd.path)
    return root, rd


@pytest.mark.parametrize(
    "argv",
    [
        ["process", "--stale", "{root}"],
        ["process", "{root}", "--stale"],
        ["process", "--stale", "--recordings", "{root}"],
        ["process", "--all", "{root}", "--rig", "no-such-rig"],
        ["fit", "--all", "{root}", "--rig", "no-such-rig"],
        ["ls", "{root}", "--stale"],
        ["ls", "--recordings", "{root}", "--stale"],
    ],
)
def test_the_recordings_directory_named_either_way(
    lab: tuple[Path, RunDir], capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    root, _ = lab
    assert main([a.format(root=root) for a in argv]) == 0
    out = capsys.readouterr().out
    if argv[0] == "ls":
        assert "0 of 1 runs stale" in out, out
    else:
        assert f"no runs to {argv[0]}" in out, out


def test_ls_lists_the_run_of_either_spelling(
    lab: tuple[Path, RunDir], capsys: pytest.CaptureFixture[str]
) -> None:
    root, rd = lab
    assert main(["ls", str(root)]) == 0
    listed = capsys.readouterr().out
    assert main(["ls", "--recordings", str(root)]) == 0
    assert capsys.readouterr().out == listed and rd.id in listed


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["process", "--stale", "{run}"], "is one run: give one RUN, or a selection"),
        (["process", "--stale", "{root}", "--recordings", "{other}"], "two recordings"),
        (["fit", "--all", "{root}/nowhere"], "no such recordings directory"),
        (["ls", "{root}", "--recordings", "{other}"], "two recordings"),
    ],
)
def test_a_wrong_directory_is_refused_naming_it(
    lab: tuple[Path, RunDir],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    said: str,
) -> None:
    root, rd = lab
    names = {"root": root, "run": rd.path, "other": tmp_path}
    assert main([a.format(**names) for a in argv]) == 2
    err = capsys.readouterr().err
    assert said in err and len(err.splitlines()) == 1
