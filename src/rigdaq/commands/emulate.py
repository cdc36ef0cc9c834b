"""``rigdaq emulate RIG``: the rig's virtual twin as a stand-alone process on a CAN bus (for a
calibration rig file, ``rigs/calibration.yaml``, the calibration bench with ``--cell`` mounted)."""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from typing import Any

from rigdaq.errors import ConfigError


def register(sub: Any) -> None:
    p = sub.add_parser(
        "emulate",
        help="run the rig's virtual twin (actuator with watchdogs, amplifiers) on a CAN bus",
        description="Emulate the rig's devices on a python-can bus in real time, with faults on "
        "a schedule (--fault) or on SIGUSR1 (--on-signal). Fault: KIND[:key=value,...], KIND "
        "one of drops, stall, bus-off, errors, interlock, amplifier-stop, duplicate, late; keys "
        "at and for [s] (for=0: for ever), probability, count, amplifier=front|rear "
        "(calibration rig: cell|reference), message=NAME (duplicate, late), by [s] (late). The "
        "amplifiers are those of the rig's channel map (any DBC and framing). SIGTERM or Ctrl-C "
        "ends it with a summary.",
    )
    p.add_argument("rig", help="rig file, e.g. rigs/multileaf-spring-only.yaml")
    p.add_argument("--interface", help="python-can interface (default: the rig file's)")
    p.add_argument("--channel", help="channel, e.g. vcan0 (default: the rig file's)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--cell", help="calibration rig: the cell mounted (a cell of its simulation)")
    p.add_argument(
        "--clock-drift",
        type=float,
        default=0.0,
        metavar="PPM",
        help="the devices' sample clock off the rig file's rate by PPM (positive: slow)",
    )
    p.add_argument(
        "--fault", action="append", default=[], metavar="SPEC", help="a fault on the schedule"
    )
    p.add_argument(
        "--on-signal", action="append", default=[], metavar="SPEC", help="a fault on SIGUSR1"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigdaq.sim.emulator import parse_fault

    faults = [parse_fault(f) for f in args.fault]
    on_signal = [parse_fault(f) for f in args.on_signal]
    name, emu = _emulator(args, faults, on_signal)
    stop = threading.Event()
    fired = threading.Event()
    previous = {
        signal.SIGTERM: signal.signal(signal.SIGTERM, lambda *_: stop.set()),
        signal.SIGUSR1: signal.signal(signal.SIGUSR1, lambda *_: fired.set()),
    }
    try:
        cfg = emu.bus_cfg
        emu.start()
        emu.say(  # once the clock runs
            f"{name} on {cfg.interface} {cfg.channel}, {emu.framing}, at {emu.rate:g} Hz "
            f"(SIGUSR1: {', '.join(args.on_signal) or 'nothing'})"
        )

        def done() -> bool:
            if fired.is_set():
                fired.clear()
                emu.fire()
            return stop.is_set()

        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C ends it, with the summary
            emu.run(done, args.duration)
    finally:
        emu.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print(emu.summary(), flush=True)
    return 0


def _emulator(args: argparse.Namespace, faults: list[Any], on_signal: list[Any]) -> Any:
    """(what is emulated, the emulator) of the rig file: a leg rig or a calibration rig."""
    from rigdaq.config.calrig import is_calibration_rig

    kw: dict[str, Any] = {"interface": args.interface, "channel": args.channel, "out": sys.stdout}
    if is_calibration_rig(args.rig):
        from rigdaq.config.calrig import load_calibration_rig
        from rigdaq.sim.calemulator import CalibrationEmulator

        if not args.cell:
            raise ConfigError("command line", "--cell", None, "the cell mounted on the bench")
        if args.clock_drift:
            raise ConfigError(
                "command line", "--clock-drift", args.clock_drift, "none with a calibration rig"
            )
        calrig = load_calibration_rig(args.rig)
        emu = CalibrationEmulator(calrig, args.cell, faults=faults, on_signal=on_signal, **kw)
        return f"{calrig.name} ({args.cell} mounted)", emu
    if args.cell:
        raise ConfigError("command line", "--cell", args.cell, "no --cell with a leg rig file")
    from rigdaq.config import load_rig
    from rigdaq.sim.emulator import Emulator

    rig = load_rig(args.rig)
    return rig.name, Emulator(
        rig, faults=faults, on_signal=on_signal, clock_drift=args.clock_drift, **kw
    )
