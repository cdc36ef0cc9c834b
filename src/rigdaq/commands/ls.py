"""``rigdaq ls [DIR]``: list the runs under a recordings directory; with a filter or ``--stale``,
from the run catalog."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigdaq.commands._catalog import add_catalog_option, add_selection_options, has_filter
from rigdaq.errors import RecordingError

if TYPE_CHECKING:
    from rigdaq.record.run import RunInfo

if TYPE_CHECKING:
    from rigdaq.catalog.db import CatalogRun
    from rigdaq.catalog.stale import StaleRun


def register(sub: Any) -> None:
    p = sub.add_parser("ls", help="list recorded runs")
    p.add_argument("dir", nargs="?", help="recordings directory (default recordings)")
    p.add_argument(
        "--recordings", metavar="DIR", help="the same as DIR (as process and fit take it)"
    )
    add_selection_options(p)
    p.add_argument(
        "--stale",
        action="store_true",
        help="runs whose calibration file has changed since their current processing",
    )
    p.add_argument(
        "--calibration",
        metavar="DIR",
        help="with --stale: compare with DIR/<CELL>.yaml (default: the files each run used)",
    )
    p.add_argument(
        "--fits", action="store_true", help="with a filter: each run's catalogued fits too"
    )
    add_catalog_option(p)
    p.set_defaults(func=run)


def line(info: RunInfo) -> str:
    """One line per run: id, state, rig, duration, steps, aborts, frames lost."""
    dur = "?" if info.duration_s is None else f"{info.duration_s:.1f} s"
    lost = info.count("recorder", "frames_lost") + info.count("link_health", "frames_lost")
    return (
        f"{info.id}  {info.state:<10} {info.rig or '?':<24} {dur:>10}  "
        f"{len(info.steps)} steps  {len(info.aborts)} aborts  {lost} lost"
    )


def catalog_line(r: CatalogRun, cell: str | None = None) -> str:
    """One line per catalogued run: id, status, rig, spring, duration, steps, lost, processing,
    and with ``cell`` that cell's calibration in it (``L4 211.54 GPa 2012-01-01``)."""
    dur = "?" if r.duration_s is None else f"{r.duration_s:.1f} s"
    text = (
        f"{r.id}  {r.status:<10} {r.rig or '?':<24} {r.spring or '?':<10} {dur:>10}  "
        f"{r.steps} steps  {r.frames_lost} lost  {r.current}"
    )
    cal = r.calibrations.get(cell or "")
    if cal is not None and cal.youngs_modulus is not None:
        text += f"  {cal.name} {cal.youngs_modulus / 1e9:g} GPa {cal.date}"
    return text


def fit_lines(r: CatalogRun) -> list[str]:
    """One indented line per catalogued fit: model, parameters, rms error, file."""
    out = []
    for f in r.fits:
        params = ", ".join(f"{k} {v:.6g}" for k, v in f["parameters"].items())
        rms = "" if f["rms_error"] is None else f", rms {f['rms_error']:.4g} N"
        out.append(f"    fit {f['model']}: {params}{rms} ({f['path']})")
    return out


def stale_line(st: StaleRun) -> str:
    """A stale run and what changed: ``L4 211.54 -> 205 GPa (2026-12-01)``."""
    parts = []
    for c in st.changes:
        old, new = c.used.youngs_modulus, c.now.youngs_modulus
        values = "changed" if old is None or new is None else f"{old / 1e9:g} -> {new / 1e9:g} GPa"
        parts.append(f"{c.cell} {values} ({c.now.date})")
    return f"{catalog_line(st.run)}  stale: {', '.join(parts)}"


def _from_catalog(args: argparse.Namespace) -> int:
    from rigdaq.catalog.db import Catalog, Selection, find_run_dirs
    from rigdaq.catalog.location import catalog_url
    from rigdaq.catalog.stale import find_stale
    from rigdaq.commands._catalog import selection_from

    with Catalog(catalog_url(args.catalog, args.dir)) as cat:
        runs = cat.select(selection_from(args, args.dir))
        if not runs and find_run_dirs(args.dir) and not cat.select(Selection(root=args.dir)):
            print(f"the catalog {cat.url} holds no run of {args.dir}: `rigdaq catalog rebuild`")
            return 0
    if not args.stale:
        for r in runs:
            print(catalog_line(r, args.cell))
            if args.fits:
                print("\n".join(fit_lines(r)) if r.fits else "    no fits")
        return 0
    stale, missing = find_stale(runs, args.calibration)
    for st in stale:
        print(stale_line(st))
    for note in missing:
        print(f"note: {note}")
    print(f"{len(stale)} of {len(runs)} runs stale")
    return 0


def run(args: argparse.Namespace) -> int:
    from rigdaq.record.run import list_runs

    if args.dir and args.recordings and Path(args.dir).resolve() != Path(args.recordings).resolve():
        raise RecordingError(
            f"two recordings directories: {args.dir} and --recordings {args.recordings}"
        )
    args.dir = args.dir or args.recordings or "recordings"
    if Path(args.dir).exists() and not Path(args.dir).is_dir():
        raise RecordingError(f"{args.dir} is not a recordings directory")
    if args.stale or args.fits or has_filter(args):
        return _from_catalog(args)
    runs = list_runs(args.dir)
    if not runs:
        print(f"no runs in {args.dir}")
    for info in runs:
        print(line(info))
    return 0
