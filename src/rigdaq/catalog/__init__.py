"""The run catalog: an index of runs (rig, spring, sequence, status, link health, every file's
hash and calibration values, fits) in SQLite beside the recordings or on a PostgreSQL server.

The recordings stay the source of truth: every row is derived from a run directory
(:mod:`rigdaq.catalog.entries`) and ``rigdaq catalog rebuild`` derives them all again. This
package's ``__init__`` imports nothing heavy; :mod:`rigdaq.catalog.db` holds the database layer
(SQLAlchemy Core, one schema for both dialects).
"""
