"""Run directories: unique ids, no overwriting, listing, summaries and the CLI commands."""

from __future__ import annotations

import argparse
import datetime as dt
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from rigdaq.commands import info as info_cmd
from rigdaq.commands import ls as ls_cmd
from rigdaq.commands import process as process_cmd
from rigdaq.commands import recover as recover_cmd
from rigdaq.errors import RecordingError
from rigdaq.record.run import finish_file, list_runs, new_run, open_run, run_info

NOW = dt.datetime(2026, 12, 14, 1, 2, 3, tzinfo=dt.UTC)


def test_run_ids_never_collide(tmp_path: Path) -> None:
    with ThreadPoolExecutor(8) as pool:
        runs = list(pool.map(lambda _: new_run(tmp_path, now=NOW), range(200)))
    ids = {r.id for r in runs}
    assert len(ids) == 200
    assert all(i.startswith("20261214-010203-") and len(i) == 22 for i in ids)


def test_run_ids_in_separate_processes(tmp_path: Path, spawn) -> None:
    code = (
        "import sys, datetime as dt; from rigdaq.record.run import new_run; "
        "print(new_run(sys.argv[1], now=dt.datetime(2026, 1, 1, tzinfo=dt.UTC)).id)"
    )
    procs = [
        spawn([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE) for _ in range(4)
    ]
    ids = set()
    for p in procs:
        out, _ = p.communicate(timeout=60)
        ids.add(out.decode().strip())
    assert len(ids) == 4


def test_finish_never_replaces(tmp_path: Path) -> None:
    final = tmp_path / "run.mcap"
    final.write_bytes(b"old")
    partial = tmp_path / "run.mcap.partial"
    partial.write_bytes(b"new")
    with pytest.raises(RecordingError, match="never replaced"):
        finish_file(partial)
    assert final.read_bytes() == b"old" and partial.read_bytes() == b"new"
    final.unlink()
    assert finish_file(partial) == final and final.read_bytes() == b"new"
    assert not partial.exists()


def test_list_and_info(live_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    runs = list_runs(live_run.path.parent)
    assert [r.id for r in runs] == [live_run.id]
    info = run_info(live_run.path)
    assert info.state == "finished" and info.rig == "multileaf-spring-only"
    assert [s["name"] for s in info.steps] == ["tare", "signal 3"]
    assert all(s["status"] == "done" for s in info.steps)
    assert info.link_health["samples_complete"] == 3000
    assert info.recorder["frames_written"]["/can/rig/rx"] == 21000
    assert list_runs(tmp_path / "none") == []
    with pytest.raises(RecordingError):
        open_run(tmp_path)


def _cli(module, argv: list[str]) -> int:  # type: ignore[no-untyped-def]
    parser = argparse.ArgumentParser()
    module.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_cli_commands(live_run, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    assert _cli(ls_cmd, ["ls", str(live_run.path.parent)]) == 0
    out = capsys.readouterr().out
    assert live_run.id in out and "finished" in out and "2 steps" in out
    assert _cli(info_cmd, ["info", str(live_run.path)]) == 0
    out = capsys.readouterr().out
    assert "step 1: signal 3 (signal) done" in out and "0 frames lost" in out
    assert _cli(process_cmd, ["process", str(live_run.path)]) == 0
    assert "3000 samples from 21000 frames" in capsys.readouterr().out
    with pytest.raises(RecordingError, match="nothing to recover"):
        _cli(recover_cmd, ["recover", str(live_run.path)])
