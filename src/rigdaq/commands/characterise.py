"""``rigdaq characterise SPRING --rig RIG [--virtual]``: the thesis's test programme, fitted and
cross-validated, with its report (docs/characterise.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "characterise",
        help="run a spring's characterisation programme, fit on some signals, validate on the rest",
    )
    p.add_argument("spring", help="spring name as the rig file gives it (multi-leaf, parabolic)")
    p.add_argument("--rig", required=True, help="rig file (its spring, setup and hanger position)")
    p.add_argument("--virtual", action="store_true", help="run on the virtual rig (stepped)")
    p.add_argument(
        "--programme",
        metavar="FILE",
        help="programme file (default rigs/sequences/programme/<spring>-<setup>.yaml; with "
        "--virtual the -short one unless --full)",
    )
    p.add_argument("--full", action="store_true", help="with --virtual: the full programme")
    p.add_argument(
        "--out", metavar="DIR", help="programme directory (default recordings/characterise/NAME)"
    )
    p.add_argument("--signals", default="rigs/signals.yaml", help="signal library file")
    p.add_argument(
        "--bootstrap", type=int, default=0, metavar="N", help="bootstrap refits per fit (default 0)"
    )
    p.add_argument("--no-networks", action="store_true", help="leave the NN emulators out")
    p.add_argument(
        "--analyse-only", action="store_true", help="record nothing: analyse the runs recorded"
    )
    p.add_argument(
        "--yes", action="store_true", help="do not wait for the operator at a hanger position"
    )
    p.set_defaults(func=run)


def _prompt(args: argparse.Namespace) -> Any:
    def ask(message: str) -> None:
        if args.virtual or args.yes:
            print(f"rigdaq characterise: {message} (not waiting: "
                  f"{'virtual rig' if args.virtual else '--yes'})")  # fmt: skip
            return
        try:
            input(f"rigdaq characterise: check {message}, then press Enter (Ctrl-C stops) ")
        except EOFError:
            from rigdaq.errors import RigdaqError

            raise RigdaqError(
                f"no operator to confirm {message} (stdin closed): confirm and rerun with --yes"
            ) from None

    return ask


def _run_one(args: argparse.Namespace, rig: Any, out: Path) -> Any:
    from rigdaq.config.validate import signal_library
    from rigdaq.devices import Driver
    from rigdaq.errors import RigdaqError
    from rigdaq.sequence.drivers import RealtimeDriver
    from rigdaq.sequence.runner import Runner
    from rigdaq.sim.drivers import SteppedDriver

    library, lib_path = signal_library(args.signals)

    def one(prun: Any) -> Path:
        driver: Driver = SteppedDriver(rig) if args.virtual else RealtimeDriver(rig)
        try:
            result = Runner(
                rig, prun.sequence, driver, root=out / "runs", library=library,
                signals_file=lib_path,
            ).run()  # fmt: skip
        finally:
            driver.close()
        if result.status != "success":
            raise RigdaqError(
                f"run {prun.name} ended {result.status}: {result.reason} (kept in "
                f"{result.run.path}; rerun the command to try it again)"
            )
        return Path(result.run.path)

    return one


def _programme(args: argparse.Namespace, rig: Any) -> Any:
    """The programme file asked for (or the rig's shipped one), checked against the rig."""
    from rigdaq.characterise.programme import default_programme, load_programme
    from rigdaq.errors import ConfigError

    if args.spring != rig.spring:
        raise ConfigError(args.rig, "spring", rig.spring, f"the spring asked for, {args.spring!r}")
    path = args.programme or default_programme(
        rig.spring, rig.setup, args.virtual and not args.full
    )
    programme = load_programme(path)
    if (programme.spring, programme.setup) != (rig.spring, rig.setup):
        raise ConfigError(
            programme.path, "spring", (programme.spring, programme.setup),
            f"the rig's spring and setup ({rig.spring}, {rig.setup})",
        )  # fmt: skip
    return programme


def _still_to_record(args: argparse.Namespace, recorded: Any, position: str) -> None:
    """What the operator does next for the runs not recorded yet (nothing if none)."""
    from rigdaq.characterise.runs import hanger_text

    if not recorded.waiting:
        return
    waiting = [r.key(position) for r in recorded.waiting]
    elsewhere = [r.position for r in recorded.waiting if r.position not in (None, position)]
    todo = (
        f"move the hangers to {hanger_text(elsewhere[0])}, set hangers.position in "
        f"{args.rig} and run this command again"
        if elsewhere
        else "run this command again without --analyse-only"
    )
    print(f"still to record: {', '.join(waiting)}; {todo}")


def run(args: argparse.Namespace) -> int:
    from rigdaq.characterise.cross_validation import NN_INPUTS, validate_programme
    from rigdaq.characterise.report import CharacteriseReport, write_report
    from rigdaq.characterise.runs import record_programme, require
    from rigdaq.commands._terminal import stderr_progress
    from rigdaq.config import load_rig

    rig = load_rig(args.rig)
    programme = _programme(args, rig)
    out = Path(args.out or Path("recordings") / "characterise" / programme.name)
    say = stderr_progress("characterise")
    if programme.shortened:
        say(f"{programme.name}: SHORTENED signals ({programme.description})")
    recorded = record_programme(
        programme, rig, out, _run_one(args, rig, out), prompt=_prompt(args), say=say,
        record=not args.analyse_only,
    )  # fmt: skip
    position = rig.hangers.position
    require(recorded, programme, position)
    networks = () if args.no_networks else tuple(NN_INPUTS)
    runs, results = validate_programme(
        programme, recorded.runs, position, bootstrap=args.bootstrap, networks=networks,
        progress=say,
    )  # fmt: skip
    waiting = tuple(r.key(position) for r in recorded.waiting)
    written = write_report(CharacteriseReport(programme, rig.name, runs, results, waiting), out)
    for cv in results:
        for (model, trained), fit in cv.fits.items():
            for w in fit.warnings:
                print(f"{cv.position} {model} on {trained}: WARNING {w}")
    print(f"wrote {written[0]} ({len(written) - 2} plots, {written[1].name})")
    _still_to_record(args, recorded, position)
    return 0
