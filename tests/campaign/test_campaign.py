"""Campaigns on real Dask clusters: ``process --stale`` on a LocalCluster of worker processes
and on a separate ``dask scheduler`` + ``dask worker`` with the catalog on PostgreSQL; a damaged
run fails alone; a worker killed mid-campaign; ``fit --all``."""

from __future__ import annotations

import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import fsspec
import h5py
import numpy as np
import pytest
import yaml
from distributed import Client, LocalCluster

from rigdaq.campaign.runner import Task, run_tasks
from rigdaq.campaign.tasks import process_task, run_access
from rigdaq.catalog.db import Catalog, Selection
from rigdaq.catalog.location import catalog_url
from rigdaq.cli import main
from rigdaq.commands._catalog import keep
from rigdaq.config._reader import file_hash
from rigdaq.errors import RecordingError
from rigdaq.record.run import RunDir

from ..catalog.runs import calibration_copy, recalibrate, record_run
from ..catalog.services import DaskProcesses, new_database

RATIO = 205e9 / 211.54e9  # the test recalibration of L4


def _lab(tmp_path: Path, n_old: int, url: str | None) -> tuple[Path, Path, list[RunDir], RunDir]:
    """``n_old`` runs with calibration A, one with B, all catalogued; then L4 of A changes."""
    root = tmp_path / "recordings"
    cal_a, cal_b = calibration_copy(tmp_path / "cal-A"), calibration_copy(tmp_path / "cal-B")
    old = [record_run(root, cal_a, seed=i) for i in range(n_old)]
    other = record_run(root, cal_b)
    for rd in (*old, other):
        assert keep(rd.path, url)
    recalibrate(cal_a)
    return root, cal_a, old, other


def _check_reprocessed(rd: RunDir, cal: Path) -> None:
    """One new processed file: L4's force scaled by the new E, the rest and run.h5 as before."""
    (new,) = (rd.path / "processed").glob("*.h5")
    with h5py.File(rd.hdf5) as f0, h5py.File(new) as f1:
        l4_0, l4_1 = f0["cells/L4/force"][()], f1["cells/L4/force"][()]
        np.testing.assert_allclose(l4_1, RATIO * l4_0, rtol=1e-9, atol=1e-6)
        np.testing.assert_array_equal(f1["cells/L5/force"][()], f0["cells/L5/force"][()])
        assert f1["meta/calibration/L4"].attrs["sha256"] == file_hash(cal / "L4.yaml")


def _stale_ids(root: Path, catalog: list[str], capsys) -> list[str]:
    assert main(["ls", str(root), "--stale", *catalog]) == 0
    return [ln.split()[0] for ln in capsys.readouterr().out.splitlines() if ln[:8].isdigit()]


def test_process_stale_on_a_local_cluster(tmp_path: Path, capsys) -> None:
    root, cal, old, other = _lab(tmp_path, 3, None)
    damaged = old.pop()
    (damaged.path / "run.mcap").write_bytes(b"\x89MCAP0\r\n damaged")
    before = file_hash(old[0].hdf5)
    assert _stale_ids(root, [], capsys) == [r.id for r in (*old, damaged)]

    code = main(["process", "--stale", "--recordings", str(root), "--workers", "2"])
    out = capsys.readouterr().out
    assert code == 1  # one run failed; the others are done
    assert "processing 3 runs on a local cluster (2 workers)" in out
    assert f"{damaged.id}: FAILED: RecordingError:" in out
    assert "2 done, 1 failed" in out
    assert sum(f"[{i}/3] " in out for i in (1, 2, 3)) == 3
    for rd in old:
        _check_reprocessed(rd, cal)
    assert file_hash(old[0].hdf5) == before  # nothing overwritten
    assert not (other.path / "processed").exists()
    assert _stale_ids(root, [], capsys) == [damaged.id]
    assert main(["ls", str(root), "--cell", "L4"]) == 0
    out = capsys.readouterr().out
    for rd in old:
        (line,) = (ln for ln in out.splitlines() if ln.startswith(rd.id))
        assert line.endswith("L4 205 GPa 2026-12-01")


def test_process_stale_on_a_scheduler_and_workers_with_postgresql(
    tmp_path: Path, pg_admin: str, capsys
) -> None:
    url = new_database(pg_admin)
    root, cal, old, other = _lab(tmp_path, 2, url)
    dask = DaskProcesses(2, tmp_path)
    try:
        code = main(["process", "--stale", "--recordings", str(root), "--catalog", url,
                     "--scheduler", dask.address])  # fmt: skip
    finally:
        dask.close()
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"processing 2 runs on {dask.address} (2 workers)" in out
    for rd in old:
        _check_reprocessed(rd, cal)
    assert _stale_ids(root, ["--catalog", url], capsys) == []
    with Catalog(catalog_url(url, root)) as c:
        runs = {r.id: r for r in c.select()}
    for rd in old:
        assert runs[rd.id].current.startswith("processed/")
        assert runs[rd.id].calibrations["L4"].youngs_modulus == 205e9
    assert runs[other.id].current == "run.h5"
    assert runs[other.id].calibrations["L4"].youngs_modulus == 211.54e9


def test_a_worker_killed_mid_campaign(tmp_path: Path) -> None:
    root, _, old, _ = _lab(tmp_path, 8, None)
    dask = DaskProcesses(2, tmp_path)
    cmd = [sys.executable, "-m", "rigdaq.cli", "process", "--stale", "--recordings", str(root),
           "--scheduler", dask.address]  # fmt: skip
    try:
        with subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) as proc:
            killed, held = dask.kill_busy_worker("rigdaq-process_task-")
            out, _ = proc.communicate(timeout=240)
    finally:
        dask.close()
    assert proc.returncode == 0, out
    assert dask.workers[killed].returncode == -9
    assert held  # it died holding a run's task: the scheduler ran that task elsewhere
    assert "8 done, 0 failed" in out
    for rd in old:
        _check_reprocessed_any(rd)


def _check_reprocessed_any(rd: RunDir) -> None:
    """Every finished processed file of ``rd`` carries the new L4 (a retried task may have
    left a ``.partial`` of the killed attempt beside it; never a finished wrong file)."""
    done = list((rd.path / "processed").glob("*.h5"))
    assert done
    for p in done:
        with h5py.File(p) as f:
            assert "205 GPa" in f["meta/calibration/L4"].attrs["yaml"]


def test_fit_all(tmp_path: Path, virtual_run: Path, capsys) -> None:
    root = tmp_path / "recordings"
    runs = [shutil.copytree(virtual_run, root / f"{virtual_run.name[:-1]}{i}") for i in range(2)]
    assert main(["catalog", "rebuild", str(root)]) == 0
    code = main(["fit", "--all", "--recordings", str(root), "--model", "elastic-linear",
                 "--bootstrap", "0", "--workers", "2", "--spring", "multi-leaf"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0, out
    assert "fitting elastic-linear to 2 runs" in out
    with Catalog(catalog_url(None, root)) as c:
        catalogued = {r.id: r for r in c.select()}
    for rd in runs:
        fit = yaml.safe_load((rd / "analysis" / "fit-elastic-linear.yaml").read_text())
        (row,) = catalogued[rd.name].fits
        assert row["model"] == "elastic-linear"
        assert row["parameters"] == {k: v["value"] for k, v in fit["parameters"].items()}
        assert row["rms_error"] == fit["rms_error"]
    assert main(["fit", "--all", "--recordings", str(root), "--step", "1"]) == 2
    assert "--step: one run's option" in capsys.readouterr().err


def test_tasks_take_fsspec_urls(tmp_path: Path) -> None:
    root, cal, old, _ = _lab(tmp_path, 1, None)
    res = process_task(f"file://{old[0].path}", str(cal))
    assert not res.error and res.entry is not None
    assert res.entry.current.calibrations["L4"].youngs_modulus == 205e9
    assert res.entry.location == ""  # a local run is named by its path
    _check_reprocessed(old[0], cal)
    failed = process_task(str(root / "no-such-run"), None)
    assert failed.error.startswith("RecordingError: ") and failed.entry is None


def test_a_run_on_a_store_is_copied_processed_and_uploaded(tmp_path: Path) -> None:
    """A store that is not a file system (fsspec's memory store, shared by the threads of an
    in-process cluster): the new file is uploaded beside the old ones, the catalog names the
    run by its URL."""
    _, cal, old, _ = _lab(tmp_path, 2, None)
    fs = fsspec.filesystem("memory")
    store = f"memory://lab-{uuid.uuid4().hex[:8]}/recordings"
    urls = []
    for rd in old:
        fs.put(str(rd.path), f"{store}/{rd.id}", recursive=True)
        urls.append(f"{store}/{rd.id}")
    before = {u: sorted(fs.find(u)) for u in urls}
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
        Catalog(f"sqlite:///{tmp_path}/store-catalog.sqlite") as cat,
    ):
        tasks = [Task(u.rsplit("/", 1)[1], process_task, (u, str(cal))) for u in urls]
        outcomes = run_tasks(client, tasks, lambda r: cat.index(r.entry) or "", lambda _: None)
        assert all(o.ok for o in outcomes), outcomes
        listed = cat.select(Selection(root=store))
    assert [r.path for r in listed] == urls
    for rd, url, entry in zip(old, urls, listed, strict=True):
        (new,) = sorted(set(fs.find(url)) - set(before[url]))
        assert new.endswith(".h5") and "/processed/" in new
        assert entry.current == new.split(f"{rd.id}/", 1)[1]
        assert entry.calibrations["L4"].youngs_modulus == 205e9
        copy = tmp_path / "download" / rd.id
        fs.get(url + "/", str(copy), recursive=True)
        _check_reprocessed(RunDir(copy), cal)
    assert not any((rd.path / "processed").exists() for rd in old)  # the local copies untouched
    with run_access(urls[0]) as ra:
        (done,) = (ra.local / "processed").glob("*.h5")
        with pytest.raises(RecordingError, match="exists: a finished file is never replaced"):
            ra.publish((done,))


def test_one_run_or_a_selection(tmp_path: Path, capsys) -> None:
    assert main(["process"]) == 2
    assert "give a RUN directory or a selection" in capsys.readouterr().err
    assert main(["process", str(tmp_path), "--all", "--workers", "0"]) == 0  # DIR, as ls DIR
    assert "no runs to process" in capsys.readouterr().out
    assert main(["process", str(tmp_path), "--workers", "2"]) == 2
    assert "--scheduler and --workers run a campaign" in capsys.readouterr().err
    assert main(["process", "--all", "--recordings", str(tmp_path), "--workers", "0"]) == 0
    assert "no runs to process" in capsys.readouterr().out
