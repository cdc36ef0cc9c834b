"""The catalog database: open (and create) it, index runs, rebuild from the recordings, select.

SQLAlchemy Core over one schema (:mod:`rigdaq.catalog.schema`): the same statements run on the
embedded SQLite file and on a lab's PostgreSQL server (psycopg 3), so nothing here depends on
the dialect. A run is indexed in one transaction (its old rows deleted, the new ones inserted),
so a reader never sees half a run.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, create_engine, delete, exists, insert, select
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError

from rigdaq.catalog import schema as s
from rigdaq.catalog.entries import FileEntry, RunEntry, now_utc, run_entry
from rigdaq.catalog.location import root_key
from rigdaq.errors import CatalogError, RecordingError
from rigdaq.record.run import MCAP_NAME, PARTIAL

__all__ = ["Catalog", "CatalogRun", "Selection", "find_run_dirs"]

_CHUNK = 500  # ids per IN (...) list: well under SQLite's bound-parameter limit


@dataclass(frozen=True)
class Selection:
    """Which runs: every given criterion must hold (dates are ISO ``YYYY-MM-DD``).

    ``cell`` keeps runs whose current processing used that cell; with ``calibrated_before``,
    only those whose calibration of it is dated before that day (any cell without ``cell``).
    """

    root: str | None = None
    rig: str | None = None
    spring: str | None = None
    status: str | None = None
    cell: str | None = None
    calibrated_before: str | None = None
    ids: tuple[str, ...] = ()


@dataclass(frozen=True)
class CatalogRun:
    """A run as the catalog holds it, with the calibrations of its current processing."""

    id: str
    path: str
    root: str
    state: str
    status: str
    rig: str
    spring: str
    setup: str
    sequence: str
    steps: int
    started_utc: str
    start_ns: int | None
    duration_s: float | None
    frames_lost: int
    samples_lost: int
    samples_incomplete: int
    rig_sha256: str
    current: str
    calibration_sha256: str
    indexed_utc: str
    calibrations: dict[str, FileEntry] = field(default_factory=dict)
    fits: tuple[dict[str, Any], ...] = ()


def find_run_dirs(root: str | Path) -> list[Path]:
    """The run directories directly under ``root`` (an MCAP, finished or not), sorted."""
    base = Path(root)
    if not base.is_dir():
        return []
    return [
        p
        for p in sorted(base.iterdir())
        if p.is_dir() and ((p / MCAP_NAME).exists() or (p / (MCAP_NAME + PARTIAL)).exists())
    ]


def _chunks(items: Sequence[str]) -> Iterator[Sequence[str]]:
    for i in range(0, len(items), _CHUNK):
        yield items[i : i + _CHUNK]


class Catalog:
    """The catalog at a SQLAlchemy URL (``rigdaq.catalog.location.catalog_url``).

    Raises
    ------
    CatalogError
        The database cannot be reached or created (the message names the URL without its
        password).
    """

    def __init__(self, url: str) -> None:
        parsed = make_url(url)
        self.url = parsed.render_as_string(hide_password=True)
        connect: dict[str, Any] = {}
        if parsed.get_backend_name() == "sqlite" and parsed.database:
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        elif parsed.get_backend_name() == "postgresql":
            connect["connect_timeout"] = 10  # a server that is down: fail in 10 s, not minutes
        self.engine = create_engine(parsed, connect_args=connect)
        with self._begin() as conn:
            s.metadata.create_all(conn)
            version = conn.execute(
                select(s.info.c.value).where(s.info.c.key == "schema")
            ).scalar_one_or_none()
            if version is None:
                conn.execute(insert(s.info).values(key="schema", value=s.SCHEMA_VERSION))
            elif version != s.SCHEMA_VERSION:
                raise CatalogError(
                    f"catalog {self.url}: schema {version}, expected {s.SCHEMA_VERSION}"
                )

    def __enter__(self) -> Catalog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the connection pool (safe to call twice)."""
        self.engine.dispose()

    def _begin(self) -> _Transaction:
        return _Transaction(self)

    # --- writing
    def index(self, rec: RunEntry) -> None:
        """Replace the rows of one run by ``rec``'s (one transaction)."""
        with self._begin() as conn:
            self._delete(conn, [rec.info.id])
            conn.execute(insert(s.runs).values(_run_row(rec)))
            for d in rec.derivations:
                if d.path != MCAP_NAME:
                    conn.execute(
                        insert(s.derived).values(
                            run_id=rec.info.id,
                            path=d.path,
                            calibration_sha256=d.calibration_sha256,
                            calibration_dir=d.calibration_dir,
                            processed_utc=d.processed_utc,
                        )
                    )
                rows = [_file_row(rec.info.id, d.path, f) for f in d.files]
                if rows:
                    conn.execute(insert(s.run_files), rows)
            if rec.fits:
                conn.execute(
                    insert(s.fits),
                    [{"run_id": rec.info.id, **f.__dict__} for f in rec.fits],
                )

    def index_run(self, path: str | Path) -> RunEntry:
        """Read a run directory (:func:`run_entry`) and index it."""
        rec = run_entry(path)
        self.index(rec)
        return rec

    def rebuild(self, root: str | Path) -> tuple[int, list[str]]:
        """Index every run under ``root`` again and drop the rows of runs no longer there.

        Returns the number indexed and one line per run that could not be read (those keep
        no rows: the recordings are the source of truth).
        """
        base = root_key(root)
        failed: list[str] = []
        seen: list[str] = []
        for p in find_run_dirs(root):
            try:
                self.index_run(p)
            except RecordingError as exc:
                failed.append(f"{p.name}: {exc}")
                continue
            seen.append(p.name)
        with self._begin() as conn:
            known = conn.execute(select(s.runs.c.id).where(s.runs.c.root == base)).scalars()
            self._delete(conn, sorted(set(known) - set(seen)))
        return len(seen), failed

    @staticmethod
    def _delete(conn: Connection, ids: Sequence[str]) -> None:
        for part in _chunks(ids):
            for table in (s.fits, s.run_files, s.derived, s.runs):
                key = table.c.id if table is s.runs else table.c.run_id
                conn.execute(delete(table).where(key.in_(part)))

    # --- reading
    def select(self, sel: Selection = Selection()) -> list[CatalogRun]:
        """The runs matching ``sel``, oldest first, with their current calibrations."""
        q = select(s.runs).order_by(s.runs.c.start_ns, s.runs.c.id)
        r = s.runs.c
        for col, value in (
            (r.root, sel.root and root_key(sel.root)),
            (r.rig, sel.rig),
            (r.spring, sel.spring),
            (r.status, sel.status),
        ):
            if value:
                q = q.where(col == value)
        if sel.ids:
            q = q.where(r.id.in_(sel.ids))
        if sel.cell or sel.calibrated_before:
            f = s.run_files.c
            used = exists().where(f.run_id == r.id, f.derived == r.current, f.kind == "calibration")
            if sel.cell:
                used = used.where(f.name == sel.cell)
            if sel.calibrated_before:
                used = used.where(f.date < sel.calibrated_before)
            q = q.where(used)
        with self._begin() as conn:
            rows = [dict(m) for m in conn.execute(q).mappings()]
            cals = self._calibrations(conn, [row["id"] for row in rows])
            fits = self._fits(conn, [row["id"] for row in rows])
        return [
            CatalogRun(**row, calibrations=cals.get(row["id"], {}), fits=fits.get(row["id"], ()))
            for row in rows
        ]

    @staticmethod
    def _calibrations(conn: Connection, ids: Sequence[str]) -> dict[str, dict[str, FileEntry]]:
        out: dict[str, dict[str, FileEntry]] = {}
        f, r = s.run_files.c, s.runs.c
        for part in _chunks(ids):
            q = (
                select(s.run_files)
                .join(s.runs, (r.id == f.run_id) & (r.current == f.derived))
                .where(f.run_id.in_(part), f.kind == "calibration")
            )
            for m in conn.execute(q).mappings():
                rec = {k: m[k] for k in FileEntry.__dataclass_fields__}
                out.setdefault(m["run_id"], {})[m["name"]] = FileEntry(**rec)
        return out

    @staticmethod
    def _fits(conn: Connection, ids: Sequence[str]) -> dict[str, tuple[dict[str, Any], ...]]:
        out: dict[str, list[dict[str, Any]]] = {}
        for part in _chunks(ids):
            q = select(s.fits).where(s.fits.c.run_id.in_(part)).order_by(s.fits.c.path)
            for m in conn.execute(q).mappings():
                out.setdefault(m["run_id"], []).append(dict(m))
        return {k: tuple(v) for k, v in out.items()}


class _Transaction:
    """``with catalog._begin() as conn``: one transaction; database errors as CatalogError."""

    def __init__(self, catalog: Catalog) -> None:
        self.catalog = catalog
        self._ctx: Any = None

    def __enter__(self) -> Connection:
        try:
            self._ctx = self.catalog.engine.begin()
            conn: Connection = self._ctx.__enter__()
            return conn
        except SQLAlchemyError as exc:
            raise _error(self.catalog.url, exc) from exc

    def __exit__(self, *exc: Any) -> None:
        try:
            self._ctx.__exit__(*exc)
        except SQLAlchemyError as err:
            raise _error(self.catalog.url, err) from err
        if isinstance(exc[1], SQLAlchemyError):
            raise _error(self.catalog.url, exc[1]) from exc[1]


def _error(url: str, exc: SQLAlchemyError) -> CatalogError:
    detail = str(getattr(exc, "orig", None) or exc).strip().splitlines()
    return CatalogError(f"catalog {url}: {detail[0] if detail else type(exc).__name__}")


def _run_row(rec: RunEntry) -> dict[str, Any]:
    info, cur = rec.info, rec.current
    health = info.link_health
    return {
        "id": info.id,
        "path": rec.location or str(info.path.resolve()),
        "root": rec.location.rsplit("/", 1)[0] if rec.location else str(info.path.resolve().parent),
        "state": info.state,
        "status": rec.status,
        "rig": info.rig,
        "spring": rec.spring,
        "setup": rec.setup,
        "sequence": rec.sequence,
        "steps": len(info.steps),
        "started_utc": info.started,
        "start_ns": info.start_ns,
        "duration_s": info.duration_s,
        "frames_lost": int(health.get("frames_lost", 0))
        + sum(int(v) for v in info.recorder.get("frames_lost", {}).values()),
        "samples_lost": int(health.get("samples_lost", 0)),
        "samples_incomplete": int(health.get("samples_incomplete", 0)),
        "rig_sha256": rec.rig_sha256,
        "current": cur.path,
        "calibration_sha256": cur.calibration_sha256,
        "indexed_utc": now_utc(),
    }


def _file_row(run_id: str, derived: str, f: FileEntry) -> dict[str, Any]:
    return {"run_id": run_id, "derived": derived, **f.__dict__}
