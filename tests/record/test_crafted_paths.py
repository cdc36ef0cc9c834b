"""A recording's metadata names calibration files by absolute and ``../`` paths: nothing is
created outside the run (the catalog's index of it included), and each refusal is one line
naming the run file, the metadata key and what a name must be."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from rigdaq.cli import main
from rigdaq.record.run import RunDir

from .damage_tools import snapshot
from .test_containment import Meta, _craft

PLAIN = "a plain file name inside the run"


def _unused_paths(outside: Path) -> Callable[[Meta], Meta]:
    """Two calibration records the rig does not use, named by an absolute and a ../ path."""

    def edit(meta: Meta) -> Meta:
        meta[f"calibration/{outside}/abs-cal"] = dict(meta["calibration/L2"])
        meta["calibration/../rel-cal"] = dict(meta["calibration/L2"])
        return meta

    return edit


def _used_path(outside: Path) -> Callable[[Meta], Meta]:
    """The rig's cell X2 named by an absolute path, its calibration record with it."""

    def edit(meta: Meta) -> Meta:
        rig = yaml.safe_load(meta["rig"]["yaml"])
        rig["loadcells"]["front"]["cells"]["X2"] = f"{outside}/abs-cal"
        meta["rig"]["yaml"] = yaml.safe_dump(rig)
        meta[f"calibration/{outside}/abs-cal"] = meta.pop("calibration/L2")
        return meta

    return edit


@pytest.fixture()
def tmp_inside(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Temporary folders (the process and catalog work folders) made under ``tmp_path``, so
    a ``../`` name from the recording would land where the snapshot sees it."""
    work = tmp_path / "tmp"
    work.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(work))
    return tmp_path


@pytest.mark.parametrize("used", [False, True])
def test_calibration_records_named_by_paths_create_nothing_outside_the_run(
    live_run: RunDir, tmp_inside: Path, capsys: pytest.CaptureFixture[str], used: bool
) -> None:
    outside = tmp_inside / "outside"
    outside.mkdir()
    run = tmp_inside / "recordings" / "run"
    run.mkdir(parents=True)
    _craft(live_run.mcap, run / "run.mcap", (_used_path if used else _unused_paths)(outside))
    before = snapshot(tmp_inside)
    status = main(["process", str(run)])
    err = capsys.readouterr().err
    after = snapshot(tmp_inside)
    new = set(after) - set(before)
    assert all(p.startswith("recordings/") for p in new), new
    assert not any(p.endswith("cal.yaml") for p in after)
    assert len(err.splitlines()) == 1 and PLAIN in err and f"{run / 'run.mcap'}: " in err
    if used:  # the rig needs it: refused, nothing written
        assert status == 2 and not new and "metadata rig (a 6clc's cells)" in err
    else:  # processed; the catalog refuses to index the crafted names, and says so
        assert status == 0 and "run catalog not updated" in err
        assert "metadata record 'calibration/../rel-cal'" in err
        assert main(["catalog", "rebuild", str(run.parent)]) == 1
        assert PLAIN in capsys.readouterr().out  # "not indexed: run: ..."
        assert snapshot(tmp_inside).keys() <= after.keys() | {"recordings/catalog.sqlite"}
