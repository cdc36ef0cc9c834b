"""``rigdaq calibrate CELL --rig RIG [--virtual | --from RUN | --interface I --channel C]``:
calibrate uni-axial cells (Kat 2012, App. A.1) on the calibration rig's bus (the hardware path,
also against ``rigdaq emulate``), on the virtual calibration rig or from a recorded run; or a
whole 6clc as a unit with ``--six-axis SIDE --virtual``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigdaq.errors import ConfigError

if TYPE_CHECKING:
    from rigdaq.calibrate.cell import CellOutcome

DEFAULT_CELLS_RIG = "rigs/multileaf-spring-only.yaml"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate uni-axial cells against the reference cell (or a 6clc as a unit)",
    )
    p.add_argument("cells", nargs="*", metavar="CELL", help="cell(s) to calibrate, e.g. L4")
    p.add_argument("--rig", default="rigs/calibration.yaml", help="calibration rig file")
    p.add_argument("--virtual", action="store_true", help="on the virtual calibration rig")
    p.add_argument("--from", dest="from_run", metavar="RUN", help="fit from a recorded run")
    p.add_argument("--interface", help="python-can interface of the rig (default: the rig file's)")
    p.add_argument("--channel", help="channel, e.g. can0 or vcan0 (default: the rig file's)")
    p.add_argument("--all", action="store_true", help="every cell of --cells-rig")
    p.add_argument("--cells-rig", default=DEFAULT_CELLS_RIG, help="rig whose cells --all takes")
    p.add_argument("--force", action="store_true", help="accept E outside the plausible range")
    p.add_argument("--calibration-dir", help="records to update (default: the rig file's)")
    p.add_argument("--out", default="recordings", help="recordings directory")
    p.add_argument("--dry-run", action="store_true", help="write nothing, show the change")
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="calibration histories per cell (>= 2: ISO 376-style statistics)",
    )
    p.add_argument(
        "--six-axis",
        metavar="SIDE",
        help="calibrate the 6clc SIDE (front/rear) of --cells-rig as a unit",
    )
    p.add_argument("--samples", type=int, default=200, help="--six-axis: samples per load case")
    p.add_argument("--seed", type=int, default=0, help="--six-axis: seed of the virtual loads")
    p.add_argument("--write-matrix", metavar="FILE", help="--six-axis: write the fitted matrix")
    p.set_defaults(func=run)


def _cells(args: argparse.Namespace) -> list[str]:
    if args.all:
        if args.cells:
            raise ConfigError("command line", "CELL", args.cells, "no cells together with --all")
        from rigdaq.config import load_rig

        return list(load_rig(args.cells_rig).cells)
    if not args.cells:
        raise ConfigError("command line", "CELL", None, "a cell name (e.g. L4) or --all")
    return list(args.cells)


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _show(o: CellOutcome, seconds: float) -> None:
    r = o.result
    verb = "written" if o.written else "not written (dry run)"
    print(f"{o.change.describe()}  [{verb}]")
    print(
        f"  E {r.youngs_modulus / 1e9:.3f} GPa (least squares {r.lstsq.youngs_modulus / 1e9:.3f}),"
        f" E*A {r.stiffness:.6g} N, max error {r.minimax.max_error:.1f} N "
        f"({r.percent_of_full_scale(r.minimax.max_error):.3f} % FS), shakedown "
        f"{r.shakedown_cycles} cycles, {seconds:.1f} s"
    )
    if o.run is not None:
        print(f"  run {o.run}" + (f", report {o.report}" if o.report else ""))


def run(args: argparse.Namespace) -> int:
    if args.six_axis:
        from rigdaq.commands._sixaxis import run_six_axis

        return run_six_axis(args)
    from rigdaq.calibrate.cell import BenchChoice, bus_bench, calibrate_cell
    from rigdaq.config.calrig import load_calibration_rig
    from rigdaq.report.calibration_report import write_report

    calrig = load_calibration_rig(args.rig)
    cells = _cells(args)
    if args.from_run is not None and args.virtual:
        raise ConfigError("command line", "--from", args.from_run, "either --from or --virtual")
    if args.from_run is not None and len(cells) != 1:
        raise ConfigError("command line", "CELL", cells, "one cell with --from")
    hardware = not args.virtual and args.from_run is None
    if not hardware and (args.interface or args.channel):
        what = "--virtual" if args.virtual else "--from"
        raise ConfigError("command line", "--interface/--channel", what, "the rig's bus only")
    if hardware and len(cells) != 1:
        raise ConfigError("command line", "CELL", cells, "one cell, the one mounted on the bench")
    cal_dir = Path(args.calibration_dir) if args.calibration_dir else None
    t_all = time.perf_counter()
    for cell in cells:
        t0 = time.perf_counter()
        bench: BenchChoice | None = None  # the bench is chosen here, at the edge
        if args.virtual:
            from rigdaq.sim.calbench import virtual_bench

            bench = virtual_bench(calrig, cell)
        elif hardware:
            bench = bus_bench(calrig, args.interface, args.channel)
        outcome = calibrate_cell(
            calrig,
            cell,
            bench,
            calibration_dir=cal_dir,
            out=Path(args.out),
            force=args.force,
            dry_run=args.dry_run,
            repeat=args.repeat,
            from_run=Path(args.from_run) if args.from_run else None,
            progress=_progress,
            report=write_report,
        )
        _show(outcome, time.perf_counter() - t0)
    if len(cells) > 1:
        print(f"{len(cells)} cells calibrated in {time.perf_counter() - t_all:.1f} s")
    return 0
