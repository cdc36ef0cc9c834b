"""``rigdaq run SEQUENCE --rig RIG [--virtual]``: run a characterisation sequence and record it."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from rigdaq.commands._catalog import add_catalog_option
from rigdaq.commands._live import add_foxglove_option, start_foxglove
from rigdaq.errors import ConfigError

if TYPE_CHECKING:
    from rigdaq.config.rig import Limits, Rig
    from rigdaq.config.sequence import SequenceConfig
    from rigdaq.devices import Driver
    from rigdaq.sequence.plan import PlannedStep
    from rigdaq.sequence.records import Subscriber
    from rigdaq.sequence.runner import RunResult


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run a sequence on the rig (or the virtual rig) and record it")
    p.add_argument("sequence", help="sequence file, e.g. rigs/sequences/demo.yaml")
    p.add_argument("--rig", required=True, help="rig file")
    p.add_argument("--virtual", action="store_true", help="run on the virtual rig")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="with --virtual: run the virtual rig on its real-time clock (default: stepped, "
        "as fast as the machine allows)",
    )
    p.add_argument("--interface", help="python-can interface (default: the rig file's)")
    p.add_argument("--channel", help="CAN channel, e.g. vcan0 (default: the rig file's)")
    p.add_argument("--resume", metavar="RUN", help="continue an aborted run from its failed step")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print the plan (steps, durations, extremes against the limits); move nothing",
    )
    p.add_argument("--out", default="recordings", help="recordings directory (default recordings)")
    p.add_argument("--signals", default="rigs/signals.yaml", help="signal library file")
    add_catalog_option(p)
    p.add_argument(
        "--force", action="store_true", help="accept values outside their usual range (warned)"
    )
    add_foxglove_option(p)
    p.set_defaults(func=run)


def summary(r: RunResult) -> str:
    lines = [
        f"run {r.run.id}: {r.status}" + (f" ({r.reason})" if r.reason else ""),
        f"steps done: {len(r.steps_done)}"
        + (f", resumed from {r.resumed_from}" if r.resumed_from else "")
        + f"; samples {r.samples}; load cycles {r.cycles:g}",
    ]
    for z in r.zero_drift:
        lines.append(f"zero drift over signal {z['signal']}: max |drift| {z['max_abs']:.2f} N")
    h = r.link_health
    lines.append(
        f"link health: samples lost {h.get('samples_lost', 0)}, incomplete "
        f"{h.get('samples_incomplete', 0)}, frames lost {h.get('frames_lost', 0)}"
    )
    files = sorted(p.name for p in r.run.path.iterdir())
    lines.append(f"files: {r.run.path}/ ({', '.join(files)})")
    return "\n".join(lines)


def plan_text(plan: tuple[PlannedStep, ...], limits: Limits) -> str:
    """The dry run's text: one line per step, then the plan's extremes against the limits."""
    from rigdaq.sequence.plan import plan_extremes

    lines = [f"{'step':>4}  {'kind':<10} {'label':<34} {'s':>8}  {'from mm':>8} {'to mm':>8}"]
    for s in plan:
        lines.append(
            f"{s.index:>4}  {s.kind:<10} {s.label:<34} {s.duration:8.2f}  "
            f"{s.start * 1e3:8.2f} {s.end * 1e3:8.2f}"
        )
    e = plan_extremes(plan)
    lo, hi = limits.stroke
    rows = [
        ("lowest position", e.minimum * 1e3, lo * 1e3, "mm", e.minimum >= lo),
        ("highest position", e.maximum * 1e3, hi * 1e3, "mm", e.maximum <= hi),
        (
            "peak |velocity|",
            e.peak_velocity * 1e3,
            limits.velocity * 1e3,
            "mm/s",
            e.peak_velocity <= limits.velocity,
        ),
        (
            "peak |acceleration|",
            e.peak_acceleration,
            limits.acceleration,
            "m/s^2",
            e.peak_acceleration <= limits.acceleration,
        ),
    ]
    lines.append(f"{len(plan)} steps, {e.duration:.1f} s")
    for name, value, bound, unit, ok in rows:
        lines.append(
            f"{name:<20} {value:10.3f} {unit:<6} limit {bound:10.3f}  {'ok' if ok else 'EXCEEDED'}"
        )
    return "\n".join(lines)


def dry_run(rig: Rig, seq: SequenceConfig, library: Any) -> int:
    """Print the plan and its extremes, then refuse it (exit 2) if it breaks a limit."""
    from rigdaq.sequence.plan import build_plan, check_plan

    plan = build_plan(seq, rig.can.setpoint.rate, library)
    print(plan_text(plan, rig.limits))
    check_plan(plan, rig.limits)
    print("dry run: the plan is within the limits; nothing was moved")
    return 0


def run(args: argparse.Namespace) -> int:
    from rigdaq.config import load_rig
    from rigdaq.config.sequence import load_sequence
    from rigdaq.config.validate import signal_library, validate_rig
    from rigdaq.sequence.drivers import RealtimeDriver
    from rigdaq.sequence.plan import checked_plan
    from rigdaq.sequence.runner import Runner

    rig = load_rig(args.rig)
    for warning in validate_rig(rig, force=args.force):
        print(warning)
    seq = load_sequence(args.sequence)
    library, lib_path = signal_library(args.signals)
    if args.dry_run:
        return dry_run(rig, seq, library)
    checked_plan(seq, rig, library)
    if args.realtime and not args.virtual:
        raise ConfigError(
            args.rig, "--realtime", True, "--virtual (hardware always runs in real time)"
        )
    driver: Driver
    where = {"interface": args.interface, "channel": args.channel}
    if args.virtual:  # the simulator is chosen here, at the edge
        from rigdaq.sim.drivers import SteppedDriver, realtime_driver

        make = realtime_driver if args.realtime else SteppedDriver
        driver = make(rig, **where)
    else:
        driver = RealtimeDriver(rig, **where)
    from rigdaq.commands._terminal import ProgressLine

    progress = ProgressLine(sys.stdout)
    fox = start_foxglove(rig, args)
    views: list[Subscriber] = [progress]
    if fox is not None:
        from rigdaq.interchange.foxglove_live import FoxgloveRun

        views.append(FoxgloveRun(fox))
    try:
        runner = Runner(
            rig,
            seq,
            driver,
            root=args.out,
            library=library,
            signals_file=lib_path,
            resume=args.resume,
            subscribers=views,
        )
        result = runner.run()
    finally:
        progress.end()
        driver.close()
        if fox is not None:
            fox.close()
    print(summary(result))
    from rigdaq.commands._catalog import keep

    keep(result.run.path, args.catalog)
    return 0 if result.status == "success" else 1
