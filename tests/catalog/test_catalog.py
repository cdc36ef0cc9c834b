"""The run catalog on SQLite and on a real PostgreSQL server: indexing by the commands' hook,
filters, stale calibrations, rebuild from the recordings, and refusals."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rigdaq.catalog.db import Catalog, Selection
from rigdaq.catalog.location import ENV, catalog_url, root_key
from rigdaq.cli import main
from rigdaq.commands._catalog import keep
from rigdaq.config._reader import file_hash
from rigdaq.errors import CatalogError

from .runs import calibration_copy, recalibrate, record_run


def _url(args: list[str], root: Path) -> str:
    return catalog_url(args[1] if args else None, root)


def _ids(out: str) -> list[str]:
    return [line.split()[0] for line in out.splitlines() if line[:8].isdigit()]


@pytest.fixture
def lab(tmp_path: Path) -> dict[str, Path]:
    """Two calibration directories (copies of the shipped one) and a recordings directory."""
    return {
        "root": tmp_path / "recordings",
        "A": calibration_copy(tmp_path / "cal-A"),
        "B": calibration_copy(tmp_path / "cal-B"),
    }


def test_index_and_filters(lab: dict[str, Path], catalog_args: list[str], capsys) -> None:
    root = lab["root"]
    a1 = record_run(root, lab["A"])
    a2 = record_run(root, lab["A"], seed=1)
    b1 = record_run(root, lab["B"], rig="parabolic-spring-only")
    aborted = record_run(root, lab["B"], abort="stroke limit")
    assert main(["catalog", "rebuild", str(root), *catalog_args]) == 0
    assert "4 runs" in capsys.readouterr().out

    def ls(*opts: str) -> list[str]:
        assert main(["ls", str(root), *opts, *catalog_args]) == 0
        return _ids(capsys.readouterr().out)

    assert ls("--rig", "parabolic-spring-only") == [b1.id]
    assert ls("--spring", "multi-leaf") == [a1.id, a2.id, aborted.id]
    assert ls("--status", "abort") == [aborted.id]
    assert ls("--status", "success", "--spring", "parabolic") == [b1.id]
    with Catalog(_url(catalog_args, root)) as cat:
        (run,) = cat.select(Selection(ids=(a1.id,)))
    l4 = run.calibrations["L4"]
    assert (l4.youngs_modulus, l4.area, l4.date) == (211.54e9, 0.00009604, "2012-01-01")
    assert l4.sha256 == file_hash(lab["A"] / "L4.yaml")
    assert Path(l4.path) == (lab["A"] / "L4.yaml").resolve()
    assert len(run.calibrations) == 12  # every assigned cell (L11 is the spare)
    assert (run.sequence, run.steps, run.frames_lost, run.current) == (
        "campaign-test",
        2,
        0,
        "run.h5",
    )
    assert run.rig_sha256 == file_hash(Path("rigs/multileaf-spring-only.yaml").resolve())


def test_stale_lists_exactly_the_affected_runs(
    lab: dict[str, Path], catalog_args: list[str], capsys
) -> None:
    root, url = lab["root"], catalog_args[1] if catalog_args else None
    old = [record_run(root, lab["A"], seed=i) for i in range(2)]
    other = record_run(root, lab["B"])
    recalibrate(lab["A"])
    new = record_run(root, lab["A"], seed=3)
    for rd in (*old, other, new):
        assert keep(rd.path, url)  # what `rigdaq run` calls after a run
    capsys.readouterr()

    assert main(["ls", str(root), "--stale", *catalog_args]) == 0
    out = capsys.readouterr().out
    assert _ids(out) == [r.id for r in old]
    assert "stale: L4 211.54 -> 205 GPa (2026-12-01)" in out
    assert "2 of 4 runs stale" in out

    assert main(["ls", str(root), "--cell", "L4", "--calibrated-before", "2026-01-01",
                 *catalog_args]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert _ids(out) == [*(r.id for r in old), other.id]
    assert "L4 211.54 GPa 2012-01-01" in out
    assert main(["ls", str(root), "--cell", "L4", *catalog_args]) == 0
    assert "L4 205 GPa 2026-12-01" in capsys.readouterr().out

    # against another directory: the runs that used A's new L4 differ from B's
    assert main(["ls", str(root), "--stale", "--calibration", str(lab["B"]), *catalog_args]) == 0
    assert _ids(capsys.readouterr().out) == [new.id]


def test_rebuild_from_the_recordings(
    lab: dict[str, Path], catalog_args: list[str], capsys, tmp_path: Path
) -> None:
    root, url = lab["root"], catalog_args[1] if catalog_args else None
    runs = [record_run(root, lab["A"], seed=i) for i in range(3)]
    for rd in runs:
        keep(rd.path, url)
    with Catalog(_url(catalog_args, root)) as cat:
        kept = [{**r.__dict__, "indexed_utc": ""} for r in cat.select()]
        with cat.engine.begin() as conn:  # lose the catalog entirely
            for table in ("fits", "run_files", "derived", "runs"):
                conn.exec_driver_sql(f"DELETE FROM {table}")
        assert cat.select() == []
    shutil.rmtree(runs[2].path)
    damaged = record_run(root, lab["A"], seed=9)
    (damaged.path / "run.mcap").write_bytes(b"not an mcap file")

    assert main(["catalog", "rebuild", str(root), *catalog_args]) == 1
    out = capsys.readouterr().out
    assert "2 runs" in out
    assert f"not indexed: {damaged.id}:" in out
    with Catalog(_url(catalog_args, root)) as cat:
        rebuilt = [{**r.__dict__, "indexed_utc": ""} for r in cat.select()]
    assert rebuilt == kept[:2]


def test_processing_is_catalogued(lab: dict[str, Path], catalog_args: list[str], capsys) -> None:
    root = lab["root"]
    rd = record_run(root, lab["A"])
    recalibrate(lab["A"])
    assert main(["process", str(rd.path), "--calibration", str(lab["A"]), *catalog_args]) == 0
    assert main(["ls", str(root), "--cell", "L4", *catalog_args]) == 0
    out = capsys.readouterr().out
    (name,) = (rd.path / "processed").iterdir()
    assert f"processed/{name.name}  L4 205 GPa 2026-12-01" in out


def test_catalog_location(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(ENV, raising=False)
    assert catalog_url(None, tmp_path) == f"sqlite:///{tmp_path.resolve()}/catalog.sqlite"
    monkeypatch.setenv(ENV, "postgresql://lab@db.example:5432/rigdaq")
    assert catalog_url(None, tmp_path) == "postgresql+psycopg://lab@db.example:5432/rigdaq"
    assert catalog_url("sqlite:////x/c.db", tmp_path) == "sqlite:////x/c.db"
    monkeypatch.delenv(ENV)
    with pytest.raises(CatalogError, match="recordings on a store need a catalog"):
        catalog_url(None, "s3://lab/recordings")
    assert root_key("s3://lab/recordings/") == "s3://lab/recordings"
    assert root_key(tmp_path / "x" / "..") == str(tmp_path.resolve())
    with pytest.raises(CatalogError, match=r"\$RIGDAQ_CATALOG: got 'mysql://x'"):
        monkeypatch.setenv(ENV, "mysql://x")
        catalog_url(None, tmp_path)


def test_refusals_are_one_line(lab: dict[str, Path], capsys, pg_admin: str) -> None:
    root = lab["root"]
    rd = record_run(root, lab["A"])
    assert main(["ls", str(root), "--cell", "L4", "--calibrated-before", "2026-13-01"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "rigdaq ls: error: --calibrated-before: got '2026-13-01', expected a date YYYY-MM-DD\n"
    )
    dead = pg_admin.rsplit(":", 1)[0] + ":1/postgres"
    assert main(["ls", str(root), "--stale", "--catalog", dead]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rigdaq ls: error: catalog postgresql+psycopg://rigdaq@127.0.0.1:1/")
    assert err.count("\n") == 1
    # a run is safe before the catalog is written: an unreachable one costs a note only
    assert not keep(rd.path, dead)
    assert "`rigdaq catalog rebuild" in capsys.readouterr().err
    assert (rd.path / "run.mcap").is_file()


def test_an_empty_catalog_says_how_to_fill_it(lab: dict[str, Path], capsys) -> None:
    record_run(lab["root"], lab["A"])
    assert main(["ls", str(lab["root"]), "--status", "success"]) == 0
    assert "`rigdaq catalog rebuild`" in capsys.readouterr().out
