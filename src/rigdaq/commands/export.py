"""``rigdaq export RUN --format mdf4|csv|parquet``: a run in the formats other tools read."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

FORMATS = ("mdf4", "csv", "parquet")
SUFFIX = {"mdf4": ".mf4", "csv": ".csv", "parquet": ".parquet"}


def register(sub: Any) -> None:
    p = sub.add_parser(
        "export", help="export a run to MDF4 (bus logging + processed channels), CSV or Parquet"
    )
    p.add_argument("run", help="run directory, e.g. recordings/20261214-010203-a1b2c3")
    p.add_argument("--format", required=True, choices=FORMATS, help="file format")
    p.add_argument("--out", metavar="FILE", help="file to write (default RUN/export/run.<ext>)")
    p.add_argument(
        "--hdf5", metavar="FILE", help="processed file to export (default the run's run.h5)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigdaq.errors import RecordingError
    from rigdaq.record.run import open_run

    rd = open_run(args.run)
    h5 = Path(args.hdf5) if args.hdf5 else rd.hdf5
    if not h5.is_file():
        raise RecordingError(f"{h5} does not exist: run `rigdaq process {rd.path}` first")
    out = Path(args.out) if args.out else rd.path / "export" / f"run{SUFFIX[args.format]}"
    if args.format == "mdf4":
        from rigdaq.interchange.mdf import export_mdf

        path, frames, rows = export_mdf(rd.source_mcap, h5, out)
        print(f"wrote {path}: {frames} frames (CAN bus logging) and {rows} processed samples")
        return 0
    from rigdaq.interchange.tables import export_table

    path, rows, columns = export_table(h5, out, args.format)
    print(f"wrote {path}: {rows} samples x {columns} channels")
    return 0
