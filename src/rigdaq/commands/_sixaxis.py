"""``rigdaq calibrate --six-axis SIDE --virtual [--write-matrix FILE]``: a whole 6clc calibrated
as a unit on the virtual rig (:mod:`rigdaq.calibrate.sixclc`), its summary printed."""

from __future__ import annotations

import argparse
from pathlib import Path

from rigdaq.errors import CalibrationError, ConfigError


def run_six_axis(args: argparse.Namespace) -> int:
    """Fit the matrix of the 6clc ``--six-axis`` of ``--cells-rig``; write it if asked."""
    from rigdaq.calibrate.sixclc import calibrate_sixclc, matrix_text, summary, write_matrix
    from rigdaq.config import load_rig

    if not args.virtual:
        raise CalibrationError("--six-axis runs on the virtual rig only: add --virtual")
    rig = load_rig(args.cells_rig)
    by_name = {lc.name: lc for lc in rig.loadcells}
    if args.six_axis not in by_name:
        raise ConfigError(rig.path, "loadcells", args.six_axis, "one of " + ", ".join(by_name))
    cal = calibrate_sixclc(by_name[args.six_axis].geometry, samples=args.samples, seed=args.seed)
    print(summary(cal, args.six_axis))
    target = getattr(args, "write_matrix", None)
    if target and not args.dry_run:
        text = matrix_text(cal, args.six_axis, f"rigdaq calibrate --six-axis, seed {args.seed}")
        write_matrix(Path(target), text)
        print(f"fitted matrix written to {target}")
    return 0
