"""The catalog's tables (SQLAlchemy Core): one schema for SQLite and PostgreSQL.

- ``runs``: one row a run: where it is, what it ran, how it ended, its link-health totals, and
  ``current``, the derived file of its newest processing (``run.h5`` or ``processed/*.h5``;
  ``run.mcap`` while it has none) whose calibration counts for ``ls --stale``.
- ``derived``: every file derived from the recording, with its combined calibration hash.
- ``run_files``: each rig, DBC, calibration, 6clc matrix, sequence and signal-library file
  embedded in the recording (``derived = 'run.mcap'``) or in a derived file: the path it was
  read from, its sha256 and, for a calibration, its values (E, A, date, method).
- ``fits``: each ``analysis/fit-*.yaml`` with its parameters and metrics.
"""

from __future__ import annotations

from sqlalchemy import (
    JSON,
    BigInteger,
    Column,
    Float,
    ForeignKey,
    Integer,
    MetaData,
    String,
    Table,
    Text,
)

__all__ = ["SCHEMA_VERSION", "derived", "fits", "info", "metadata", "run_files", "runs"]

SCHEMA_VERSION = "1"

metadata = MetaData()

info = Table(
    "catalog_info",
    metadata,
    Column("key", String(64), primary_key=True),
    Column("value", Text, nullable=False),
)

runs = Table(
    "runs",
    metadata,
    Column("id", String(128), primary_key=True),
    Column("path", Text, nullable=False),
    Column("root", Text, nullable=False, index=True),
    Column("state", String(16), nullable=False),
    Column("status", String(16), nullable=False, index=True),
    Column("rig", String(256), nullable=False, index=True),
    Column("spring", String(64), nullable=False, index=True),
    Column("setup", String(64), nullable=False),
    Column("sequence", String(256), nullable=False),
    Column("steps", Integer, nullable=False),
    Column("started_utc", String(32), nullable=False),
    Column("start_ns", BigInteger),
    Column("duration_s", Float),
    Column("frames_lost", BigInteger, nullable=False),
    Column("samples_lost", BigInteger, nullable=False),
    Column("samples_incomplete", BigInteger, nullable=False),
    Column("rig_sha256", String(80), nullable=False),
    Column("current", Text, nullable=False),
    Column("calibration_sha256", String(80), nullable=False),
    Column("indexed_utc", String(32), nullable=False),
)


def _run_id() -> Column[str]:
    return Column("run_id", String(128), ForeignKey("runs.id"), primary_key=True)


derived = Table(
    "derived",
    metadata,
    _run_id(),
    Column("path", Text, primary_key=True),
    Column("calibration_sha256", String(80), nullable=False),
    Column("calibration_dir", Text, nullable=False),
    Column("processed_utc", String(32), nullable=False),
)

run_files = Table(
    "run_files",
    metadata,
    _run_id(),
    Column("derived", Text, primary_key=True),
    Column("kind", String(16), primary_key=True),
    Column("name", String(128), primary_key=True),
    Column("path", Text, nullable=False),
    Column("sha256", String(80), nullable=False),
    Column("youngs_modulus", Float),
    Column("area", Float),
    Column("date", String(10), index=True),
    Column("method", String(16)),
)

fits = Table(
    "fits",
    metadata,
    _run_id(),
    Column("path", Text, primary_key=True),
    Column("model", String(32), nullable=False, index=True),
    Column("run_file", Text, nullable=False),
    Column("samples", BigInteger),
    Column("rms_error", Float),
    Column("parameters", JSON, nullable=False),
    Column("metrics", JSON, nullable=False),
)
