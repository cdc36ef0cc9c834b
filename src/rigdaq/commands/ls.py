"""``rigdaq ls [DIR]``: list the runs under a recordings directory."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rigdaq.record.run import RunInfo


def register(sub: Any) -> None:
    p = sub.add_parser("ls", help="list recorded runs")
    p.add_argument("dir", nargs="?", default="recordings", help="recordings directory")
    p.set_defaults(func=run)


def line(info: RunInfo) -> str:
    """One line per run: id, state, rig, duration, steps, aborts, frames lost."""
    dur = "?" if info.duration_s is None else f"{info.duration_s:.1f} s"
    lost = sum(info.recorder.get("frames_lost", {}).values()) + int(
        info.link_health.get("frames_lost", 0)
    )
    return (
        f"{info.id}  {info.state:<10} {info.rig or '?':<24} {dur:>10}  "
        f"{len(info.steps)} steps  {len(info.aborts)} aborts  {lost} lost"
    )


def run(args: argparse.Namespace) -> int:
    from rigdaq.record.run import list_runs

    runs = list_runs(args.dir)
    if not runs:
        print(f"no runs in {args.dir}")
    for info in runs:
        print(line(info))
    return 0
