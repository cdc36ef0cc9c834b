"""Fixtures of the catalog tests: a PostgreSQL server for the session, and a catalog URL per
test on SQLite (the default beside the recordings) or on a new PostgreSQL database."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from .services import new_database, postgres_server


@pytest.fixture(scope="session")
def pg_admin() -> Iterator[str]:
    with postgres_server() as url:
        yield url


@pytest.fixture(params=["sqlite", "postgresql"])
def catalog_args(request: pytest.FixtureRequest) -> list[str]:
    """The ``--catalog`` options of a command: none (SQLite beside the recordings) or a new
    PostgreSQL database."""
    if request.param == "sqlite":
        return []
    return ["--catalog", new_database(request.getfixturevalue("pg_admin"))]
