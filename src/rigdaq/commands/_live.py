"""``--foxglove [PORT]`` for ``rigdaq monitor`` and ``rigdaq run``: the option and its server."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rigdaq.config import Rig
    from rigdaq.interchange.foxglove_live import FoxgloveLive

DEFAULT_PORT = 8765


def add_foxglove_option(p: argparse.ArgumentParser) -> None:
    """Add ``--foxglove [PORT]`` (default port 8765) and ``--foxglove-host``."""
    p.add_argument(
        "--foxglove",
        nargs="?",
        type=int,
        const=DEFAULT_PORT,
        metavar="PORT",
        help=f"also serve the live data to Foxglove over WebSocket (port {DEFAULT_PORT} unless "
        "given; layout: rigs/foxglove/rigdaq-layout.json)",
    )
    p.add_argument(
        "--foxglove-host",
        default="127.0.0.1",
        metavar="HOST",
        help="address the Foxglove server binds (default 127.0.0.1: this machine only)",
    )


def start_foxglove(rig: Rig, args: argparse.Namespace) -> FoxgloveLive | None:
    """The Foxglove server ``--foxglove`` asks for (None without it); says where on stderr."""
    if args.foxglove is None:
        return None
    from rigdaq.interchange.foxglove_live import FoxgloveLive

    live = FoxgloveLive(
        rig.cells, [lc.name for lc in rig.loadcells], port=args.foxglove, host=args.foxglove_host
    )
    print(f"Foxglove: open connection {live.url}", file=sys.stderr, flush=True)
    return live
