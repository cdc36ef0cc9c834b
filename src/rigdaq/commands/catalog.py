"""``rigdaq catalog rebuild [DIR]``: index every run under a recordings directory again."""

from __future__ import annotations

import argparse
from typing import Any

from rigdaq.commands._catalog import add_catalog_option


def register(sub: Any) -> None:
    p = sub.add_parser("catalog", help="the run catalog (an index of the recordings)")
    cmd = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = cmd.add_parser("rebuild", help="index every run under DIR from its files again")
    r.add_argument("dir", nargs="?", default="recordings", help="recordings directory")
    add_catalog_option(r)
    r.set_defaults(func=rebuild)


def rebuild(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rigdaq.catalog.db import Catalog
    from rigdaq.catalog.location import catalog_url
    from rigdaq.errors import RecordingError

    if not Path(args.dir).is_dir():
        raise RecordingError(f"{args.dir} is not a recordings directory")
    with Catalog(catalog_url(args.catalog, args.dir)) as cat:
        n, failed = cat.rebuild(args.dir)
        print(f"catalog {cat.url}: {n} runs of {args.dir} indexed")
    for line in failed:
        print(f"not indexed: {line}")
    return 1 if failed else 0
