"""Which catalog a command uses: its ``--catalog URL``, else ``$RIGDAQ_CATALOG``, else SQLite
beside the recordings (``<recordings>/catalog.sqlite``)."""

from __future__ import annotations

import os
from pathlib import Path

from rigdaq.errors import CatalogError

__all__ = ["ENV", "FILE_NAME", "catalog_url", "root_key"]

ENV = "RIGDAQ_CATALOG"
FILE_NAME = "catalog.sqlite"
_SCHEMES = ("sqlite", "postgresql")


def catalog_url(option: str | None, recordings: str | Path) -> str:
    """The SQLAlchemy URL of the catalog (``postgresql://`` is served by psycopg 3).

    Raises
    ------
    CatalogError
        The URL names another database than SQLite or PostgreSQL.
    """
    url = option or os.environ.get(ENV) or ""
    if not url and "://" in str(recordings):
        raise CatalogError(
            f"{recordings}: recordings on a store need a catalog: --catalog URL or ${ENV}"
        )
    if not url:
        return f"sqlite:///{(Path(recordings).resolve() / FILE_NAME)}"
    scheme, sep, rest = url.partition("://")
    dialect = scheme.split("+", 1)[0]
    if not sep or dialect not in _SCHEMES:
        where = "--catalog" if option else f"${ENV}"
        raise CatalogError(f"{where}: got {url!r}, expected sqlite:///FILE or postgresql://...")
    if scheme == "postgresql":
        return f"postgresql+psycopg://{rest}"
    return url


def root_key(root: str | Path) -> str:
    """How the catalog names a recordings directory: its absolute path, or a store's URL."""
    text = str(root)
    return text.rstrip("/") if "://" in text else str(Path(text).resolve())
