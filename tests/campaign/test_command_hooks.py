"""``rigdaq run`` and ``rigdaq fit`` keep the catalog: the run and its fit are listed without a
rebuild."""

from __future__ import annotations

import shutil
from pathlib import Path

from rigdaq.catalog.db import Catalog
from rigdaq.catalog.location import catalog_url
from rigdaq.cli import main

from .conftest import ROOT, SEQUENCE


def test_run_is_catalogued(tmp_path: Path, capsys) -> None:
    seq = tmp_path / "sequence.yaml"
    seq.write_text(SEQUENCE.replace("signal: {name: 1m-short}", "dwell: {duration: 1 s}"))
    root = tmp_path / "recordings"
    rig = str(ROOT / "rigs" / "parabolic-spring-only.yaml")
    assert main(["run", str(seq), "--rig", rig, "--virtual", "--out", str(root)]) == 0
    (run,) = (p for p in root.iterdir() if p.is_dir())
    capsys.readouterr()
    assert main(["ls", str(root), "--spring", "parabolic", "--status", "success"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"{run.name}  success    parabolic-spring-only")
    assert "2 steps  0 lost  run.h5" in line


def test_fit_is_catalogued(tmp_path: Path, virtual_run: Path, capsys) -> None:
    run = shutil.copytree(virtual_run, tmp_path / "recordings" / virtual_run.name)
    assert main(["fit", str(run), "--model", "elastic-linear", "--bootstrap", "0"]) == 0
    assert "note:" not in capsys.readouterr().err
    with Catalog(catalog_url(None, run.parent)) as cat:
        (entry,) = cat.select()
    (fit,) = entry.fits
    assert (fit["path"], fit["model"]) == ("analysis/fit-elastic-linear.yaml", "elastic-linear")
    assert fit["parameters"]["k"] > fit["parameters"]["kL"] > 0
    capsys.readouterr()
    assert main(["ls", str(run.parent), "--fits"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(entry.id)
    k = fit["parameters"]["k"]
    assert out[1].startswith(f"    fit elastic-linear: k {k:.6g}, kL ")
    assert out[1].endswith(" N (analysis/fit-elastic-linear.yaml)")
