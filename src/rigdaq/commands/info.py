"""``rigdaq info RUN``: summarise one run (files, steps, duration, link health, aborts)."""

from __future__ import annotations

import argparse
from typing import Any

from rigdaq.record.run import RunInfo, run_info


def register(sub: Any) -> None:
    p = sub.add_parser("info", help="summarise a recorded run")
    p.add_argument("run", help="run directory")
    p.set_defaults(func=run)


def summary(info: RunInfo) -> str:
    """The text ``rigdaq info`` prints."""
    dur = "?" if info.duration_s is None else f"{info.duration_s:.1f} s"
    lines = [
        f"run {info.id} ({info.state}) rig {info.rig or '?'}",
        f"started {info.started}, duration {dur}",
        "exit status: "
        + (
            "? (no stop record: the run did not finish; see rigdaq recover)"
            if info.exit_status is None
            else info.exit_status + (f" ({info.stop_reason})" if info.stop_reason else "")
        ),
        "files: " + ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in info.files.items()),
    ]
    for s in info.steps:
        lines.append(
            f"  step {s.get('index')}: {s.get('name', '')} ({s.get('type', '')}) {s['status']}"
        )
    for a in info.aborts:
        lines.append(f"  abort: {a}")
    lh = info.link_health
    if lh:
        lines.append(
            f"link health: {lh.get('frames_lost', 0)} frames lost, "
            f"{lh.get('samples_lost', 0)} samples lost, "
            f"{lh.get('samples_incomplete', 0)} incomplete"
        )
    rec = info.recorder
    if rec:
        lines.append(
            f"recorder: {sum(rec.get('frames_written', {}).values())} frames written, "
            f"{sum(rec.get('frames_lost', {}).values())} refused, {rec.get('chunks', 0)} chunks"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    print(summary(run_info(args.run)))
    return 0
