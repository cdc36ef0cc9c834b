"""`rigdaq recover` of a run whose run.mcap exists says what that file is."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rigdaq.cli import main
from rigdaq.record.run import RunDir

from .damage_tools import snapshot


@pytest.mark.parametrize(
    ("kind", "said"),
    [
        ("finished", "has a finished run.mcap: nothing to recover"),
        ("text", "is not an MCAP file (its first bytes are not the MCAP magic"),
        ("empty", "is not an MCAP file (its first bytes are not the MCAP magic, 0 bytes)"),
        ("unfinished", "is an MCAP that does not end with the MCAP magic"),
    ],
)
def test_recover_says_what_run_mcap_is(
    live_run: RunDir, tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str, said: str
) -> None:
    run = Path(shutil.copytree(live_run.path, tmp_path / "run"))
    mcap = run / "run.mcap"
    data = mcap.read_bytes()
    if kind == "text":
        mcap.write_text("date Mon Dec 22 10:00:00 2026\nbase hex timestamps absolute\n")
    elif kind == "empty":
        mcap.write_bytes(b"")
    elif kind == "unfinished":
        mcap.write_bytes(data[: len(data) // 2])
    before = snapshot(run)
    assert main(["recover", str(run)]) == 2
    err = capsys.readouterr().err
    assert said in err and len(err.splitlines()) == 1
    if kind in ("text", "empty"):
        assert "finished" not in err  # it was called "a finished run.mcap"
    assert snapshot(run) == before
