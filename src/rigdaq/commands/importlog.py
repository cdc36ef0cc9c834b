"""``rigdaq import LOG --rig RIG``: a BLF, ASC, candump or MF4 bus log becomes a rigdaq run.

(The module is ``importlog``: ``import`` is a Python keyword.)
"""

from __future__ import annotations

import argparse
from typing import Any

from rigdaq.errors import ConfigError


def register(sub: Any) -> None:
    p = sub.add_parser(
        "import", help="make a run (MCAP + HDF5) from a BLF, ASC, candump -l or MF4 bus log"
    )
    p.add_argument("log", help="bus log: .blf, .asc, .log (candump -l), .trc, .csv or .mf4")
    p.add_argument("--rig", required=True, help="rig file the log was recorded on")
    p.add_argument("--out", default="recordings", help="recordings directory (default recordings)")
    p.add_argument(
        "--bus",
        action="append",
        default=[],
        metavar="BUS=CHANNEL",
        help="the rig bus of a log channel (repeatable; the channels not given are left out and "
        "counted; default: the bus whose channel the log names, or the rig's only bus for a log "
        "of one channel)",
    )
    p.add_argument(
        "--tare",
        metavar="START:STOP",
        help="zero the cells over samples [START, STOP) of /sample, from STOP on",
    )
    p.set_defaults(func=run)


def _buses(pairs: list[str]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        bus, sep, channel = pair.partition("=")
        if not sep or not bus or not channel:
            raise ConfigError("command line", "--bus", pair, "BUS=CHANNEL, e.g. rig=can0")
        out[channel] = bus
    return out


def _tare(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    start, sep, stop = text.partition(":")
    if sep and start.isdigit() and stop.isdigit() and int(start) < int(stop):
        return int(start), int(stop)
    raise ConfigError("command line", "--tare", text, "START:STOP sample numbers, START < STOP")


def run(args: argparse.Namespace) -> int:
    from rigdaq.config import load_rig
    from rigdaq.interchange.importer import import_log

    rig = load_rig(args.rig)
    result = import_log(args.log, rig, args.out, buses=_buses(args.bus), tare=_tare(args.tare))
    frames = ", ".join(f"{k} {v}" for k, v in sorted(result.frames.items()))
    res = result.processed
    lost = res.link_health.get("frames_lost", 0)
    print(f"run {result.run.id}: {frames} frames from {args.log}")
    if result.left_out:
        out = ", ".join(f"channel {c} {n}" for c, n in sorted(result.left_out.items()))
        print(f"left out (no --bus): {out} frames")
    print(f"wrote {res.path}: {res.rows} samples, {lost} frames lost")
    if not result.damage:
        return 0
    from rigdaq.record.losses import DATA_LOST

    read = result.damage[-1].frames_read
    print(f"DATA LOST reading {args.log}: the log is cut or damaged; the {read} frames read "
          "before are imported")  # fmt: skip
    print("\n".join(f"  damaged: {d.describe()}" for d in result.damage))
    return DATA_LOST
