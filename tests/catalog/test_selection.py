"""Property: the catalog's SQL selection equals the same filters applied in Python, on SQLite
and PostgreSQL, for random catalogs (rigs, springs, statuses, several processings per run,
calibration dates per cell); only the current processing's calibrations count."""

from __future__ import annotations

import itertools
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigdaq.catalog.db import Catalog, Selection
from rigdaq.catalog.entries import Derivation, FileEntry, RunEntry, run_status
from rigdaq.catalog.location import catalog_url
from rigdaq.record.run import RunInfo

from .services import new_database

RIGS = ("multileaf-spring-only", "parabolic-spring-only")
SPRINGS = ("multi-leaf", "parabolic")
STATUSES = ("success", "abort", "fail")
CELLS = ("L4", "L5")
DATES = ("2012-01-01", "2020-06-30", "2026-12-01")
_ids = itertools.count()


def _cal(cell: str, date: str) -> FileEntry:
    return FileEntry("calibration", cell, f"/cal/{cell}.yaml", f"sha256:{cell}{date}", 2e11, 1e-4,
                      date, "minimax")  # fmt: skip


@st.composite
def entries(draw: st.DrawFn) -> RunEntry:
    n = next(_ids)
    derivations = []
    for k in range(draw(st.integers(1, 3))):
        cals = tuple(_cal(c, draw(st.sampled_from(DATES))) for c in CELLS if draw(st.booleans()))
        path = "run.mcap" if k == 0 else f"processed/{k}.h5"
        derivations.append(Derivation(path, f"sha256:{n}-{k}", "/cal", f"2026-01-0{k + 1}", cals))
    info = RunInfo(f"20260101-000000-{n:06x}", Path(f"/rec/{n}"), "finished",
                   rig=draw(st.sampled_from(RIGS)), start_ns=n)  # fmt: skip
    return RunEntry(info, draw(st.sampled_from(STATUSES)), draw(st.sampled_from(SPRINGS)),
                     "spring-only", "seq", "sha256:rig", tuple(derivations))  # fmt: skip


selections = st.builds(
    Selection,
    rig=st.none() | st.sampled_from(RIGS),
    spring=st.none() | st.sampled_from(SPRINGS),
    status=st.none() | st.sampled_from(STATUSES),
    cell=st.none() | st.sampled_from(CELLS),
    calibrated_before=st.none() | st.sampled_from(DATES),
)


def _expected(recs: list[RunEntry], sel: Selection) -> list[str]:
    out = []
    for r in recs:
        cals = r.current.calibrations
        used = [c for c in cals.values() if sel.cell in (None, c.name)]
        dated = [c for c in used if sel.calibrated_before is None or c.date < sel.calibrated_before]
        if (
            sel.rig in (None, r.info.rig)
            and sel.spring in (None, r.spring)
            and sel.status in (None, r.status)
            and (not (sel.cell or sel.calibrated_before) or dated)
        ):
            out.append(r.info.id)
    return out


def _check(url: str, recs: list[RunEntry], sels: list[Selection]) -> None:
    with Catalog(url) as cat:
        for r in recs:
            cat.index(r)
        for sel in sels:
            got = cat.select(sel)
            assert [r.id for r in got] == _expected(recs, sel)
            for r in got:
                assert set(r.calibrations) == {c.name for c in _by_id(recs, r.id).current.files}


def _by_id(recs: list[RunEntry], run_id: str) -> RunEntry:
    return next(r for r in recs if r.info.id == run_id)


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(entries(), min_size=1, max_size=8), st.lists(selections, min_size=1, max_size=4))
def test_selection_on_sqlite(tmp_path: Path, recs: list[RunEntry], sels: list[Selection]) -> None:
    _check(f"sqlite:///{tmp_path}/c-{next(_ids)}.sqlite", recs, sels)


@settings(max_examples=10, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(entries(), min_size=1, max_size=8), st.lists(selections, min_size=1, max_size=4))
def test_selection_on_postgresql(
    pg_admin: str, recs: list[RunEntry], sels: list[Selection]
) -> None:
    _check(catalog_url(new_database(pg_admin), "."), recs, sels)


def test_run_status() -> None:
    info = RunInfo("x", Path("x"), "finished", steps=[{"status": "done"}])
    assert run_status(info) == "success"
    info.steps.append({"status": "aborted"})
    assert run_status(info) == "abort"
    info.steps.append({"status": "failed"})
    assert run_status(info) == "fail"
    assert run_status(RunInfo("x", Path("x"), "recovered")) == "recovered"
    assert run_status(RunInfo("x", Path("x"), "unfinished", aborts=["stop"])) == "abort"
