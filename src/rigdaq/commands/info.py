"""``rigdaq info RUN``: summarise one run (files, steps, duration, link health, aborts)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rigdaq.record.run import RunInfo


def register(sub: Any) -> None:
    p = sub.add_parser("info", help="summarise a recorded run")
    p.add_argument("run", help="run directory")
    p.add_argument(
        "--quick", action="store_true", help="read the metadata only (chunks are not checked)"
    )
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
    if info.link_health:
        lines.append(
            f"link health: {info.count('link_health', 'frames_lost')} frames lost, "
            f"{info.count('link_health', 'samples_lost')} samples lost, "
            f"{info.count('link_health', 'samples_incomplete')} incomplete"
        )
        nodes = info.link_health.get("canopen")
        for name, node in (nodes if isinstance(nodes, dict) else {}).items():
            h = node if isinstance(node, dict) else {}
            lines.append(
                f"  CANopen node {name}: {h.get('state') or '?'}, fault {h.get('fault') or 'none'}"
                f", scaling {h.get('scaling') or '?'}"
            )
    if info.recorder:
        lines.append(
            f"recorder: {info.count('recorder', 'frames_written')} frames written, "
            f"{info.count('recorder', 'frames_lost')} refused, "
            f"{info.count('recorder', 'chunks')} chunks"
        )
    losses = info.losses
    if losses is not None and losses:
        lines.append(
            f"DATA LOST in the recording: {losses.frames_lost} frames over "
            f"{losses.seconds_lost:.3f} s (every intact chunk is kept)"
        )
        lines += losses.lines()
    elif losses is not None:
        lines.append("recording verified: every chunk intact, frame sequences contiguous")
    else:
        lines += [f"  damaged: {d.describe()}" for d in info.damage]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from rigdaq.record.losses import DATA_LOST
    from rigdaq.record.run import run_info

    info = run_info(args.run, verify=not args.quick)
    print(summary(info))
    return DATA_LOST if info.damage or info.losses else 0
