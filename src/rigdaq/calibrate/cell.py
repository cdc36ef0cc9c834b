"""One cell calibrated end to end: checks, the recorded run, the fit, the report, the record.

Refusals come before anything is written where they can be known up front (unknown cell,
force histories beyond the reference cell's full scale or the rig's limits); refusals found
by measuring (disconnected, reversed, saturating reference, no return to zero, implausible E)
end the recorded run with an ``abort`` event, and no calibration record is touched.

The bench is chosen by the command handler and handed in (:class:`BenchChoice`): the rig's bus
(:func:`bus_bench`: :class:`~rigdaq.calibrate.busbench.BusBench`, real time against the bench or
``rigdaq emulate``) or the virtual calibration rig (:func:`rigdaq.sim.calbench.virtual_bench`,
simulator code in sim/). A session that fails on the bus (a dead emulator, a trip, a
lost frame) is refused like a measured refusal: the recorded run is finished and kept, with
its ``abort`` event, and nothing else is written.
"""

from __future__ import annotations

import datetime as dt
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigdaq.calibrate.bench import FrameSink
from rigdaq.calibrate.procedure import (
    CalibrationData,
    CalibrationResult,
    Progress,
    check_modulus,
    check_plan,
    run_procedure,
)
from rigdaq.calibrate.session import (
    RecordedBench,
    ReplayBench,
    finish_recording,
    open_recording,
    save_data,
    session_metadata,
)
from rigdaq.config.calibration import CELL_NAME, CellCalibration, load_calibration
from rigdaq.config.calrig import CalibrationRig
from rigdaq.config.calwrite import CalibrationChange, proposed_change, write_calibration
from rigdaq.errors import CalibrationError, RigdaqError
from rigdaq.loadcell.calstats import NOT_ACCREDITED

if TYPE_CHECKING:
    from rigdaq.record.run import RunDir


ReportWriter = Callable[..., Path]
"""``write(folder, result, data, run_id=..., reference=...) -> report path``."""


@dataclass(frozen=True)
class BenchChoice:
    """The bench a calibration runs on, chosen by the command handler: ``open(sink)`` opens it
    (``sink`` gets every frame: the recorder's ``put_frames``); ``virtual``, ``fault`` and
    ``bus`` are what the run's metadata says of it."""

    open: Callable[[FrameSink], Any]
    virtual: bool
    fault: str | None = None
    bus: str = ""


@dataclass(frozen=True)
class CellOutcome:
    """What ``calibrate_cell`` did: the result, the change shown, the run and report paths."""

    result: CalibrationResult
    change: CalibrationChange
    written: bool
    run: Path | None
    report: Path | None


def record_path(calibration_dir: Path, cell: str) -> Path:
    """``<calibration_dir>/<cell>.yaml``."""
    return Path(calibration_dir) / f"{cell}.yaml"


def known_record(calibration_dir: Path, cell: str) -> CellCalibration:
    """The cell's current record; unknown cells are refused (the area comes from it)."""
    if not CELL_NAME.match(cell):
        raise CalibrationError(f"{cell!r} is not a cell name (such as L4)")
    path = record_path(calibration_dir, cell)
    if not path.is_file():
        known = sorted(p.stem for p in Path(calibration_dir).glob("*.yaml"))
        raise CalibrationError(
            f"unknown cell {cell!r}: no {path} (known cells: {', '.join(known) or 'none'}); "
            "create its record with the measured area first"
        )
    return load_calibration(path)


def _area_source(rec: CellCalibration) -> str:
    what = "nominal (not measured)" if rec.area_nominal else "measured"
    return f"{what}, from {rec.path.name} ({rec.source})"


def write_record(
    path: Path, result: CalibrationResult, run_id: str, reference: str, *, dry_run: bool
) -> tuple[CalibrationChange, bool]:
    """Step 5: the change old -> new, and the new record unless ``dry_run``."""
    change = proposed_change(path, result.cell, result.youngs_modulus, result.area)
    if dry_run:
        return change, False
    old = load_calibration(path) if path.exists() else None
    note = f"minimax fit; least squares gave {result.lstsq.youngs_modulus / 1e9:.4f} GPa"
    if result.iso376 is not None:
        note += f"; {NOT_ACCREDITED}"
    if result.forced:
        note += "; E outside the plausible range, accepted with --force"
    write_calibration(
        path,
        result.cell,
        result.youngs_modulus,
        result.area,
        method="minimax",
        source=f"rigdaq calibrate, run {run_id or 'offline'}, against {reference}",
        date=dt.datetime.now(dt.UTC).date().isoformat(),
        note=note,
        area_nominal=old.area_nominal if old else False,
    )
    return change, True


def _keep(
    folder: Path,
    result: CalibrationResult,
    data: CalibrationData,
    run_id: str,
    reference: str,
    report: ReportWriter | None,
) -> Path | None:
    """The fit's data into ``folder`` and, with a writer, its report; the report's path."""
    save_data(folder / "calibration.npz", result, data)
    return (
        None if report is None else report(folder, result, data, run_id=run_id, reference=reference)
    )


def calibrate_cell(
    calrig: CalibrationRig,
    cell: str,
    bench: BenchChoice | None = None,
    *,
    calibration_dir: Path | None = None,
    out: Path = Path("recordings"),
    force: bool = False,
    dry_run: bool = False,
    repeat: int = 1,
    from_run: Path | None = None,
    progress: Progress | None = None,
    report: ReportWriter | None = None,
) -> CellOutcome:
    """Calibrate ``cell`` on ``bench`` (chosen by the caller: :func:`bus_bench`, or the virtual
    calibration rig, :func:`rigdaq.sim.calbench.virtual_bench`) or from a recorded run.

    ``dry_run`` writes nothing: the run goes to a temporary directory and the record is only
    compared. With ``from_run`` the fit is redone from the recorded frames (the report and
    data go into a new ``refit-<time>/`` folder of that run). The calibration record is
    written into ``calibration_dir`` (default the rig file's), its previous values kept in its
    history; the report by ``report``, where given (``rigdaq calibrate`` hands in
    :func:`rigdaq.report.calibration_report.write_report`: report sits above calibrate).
    """
    cal_dir = Path(calibration_dir) if calibration_dir is not None else calrig.calibration_dir
    rec = known_record(cal_dir, cell)
    if rec.area <= 0:
        raise CalibrationError(f"cell {cell}: no area in {rec.path}")
    if from_run is not None:
        run = Path(from_run)
        return _offline(
            calrig, cell, rec, run, dry_run, report, force=force, repeat=repeat, progress=progress
        )
    if bench is None:
        raise CalibrationError(f"cell {cell}: no bench and no recorded run to calibrate on")
    check_plan(calrig, calrig.can.sample_rate)
    with tempfile.TemporaryDirectory(prefix="rigdaq-cal-dry-") as tmp:
        root = Path(tmp) if dry_run else Path(out)
        rd, result, data = _measure(
            calrig, cell, rec, bench, root, force=force, repeat=repeat, progress=progress
        )
        ref = calrig.reference_name
        kept = None if dry_run else _keep(rd.path, result, data, rd.id, ref, report)
        change, written = write_record(
            rec.path, result, rd.id, calrig.reference_name, dry_run=dry_run
        )
    _step5(progress, change.describe(), written)
    return CellOutcome(result, change, written, None if dry_run else rd.path, kept)


def _measure(
    calrig: CalibrationRig,
    cell: str,
    rec: CellCalibration,
    bench: BenchChoice,
    root: Path,
    **steps: Any,
) -> tuple[RunDir, CalibrationResult, CalibrationData]:
    """Steps 1-4 on the bench, recorded as a run under ``root``; the run is finished (with an
    ``abort`` event on a refusal) whatever happens."""
    meta = session_metadata(
        calrig, cell, "", record=rec.path, virtual=bench.virtual, fault=bench.fault, bus=bench.bus
    )
    rd, recorder = open_recording(root, calrig, meta)
    abort: str | None = "interrupted"
    try:
        with bench.open(recorder.put_frames) as b:
            result, data = run_procedure(
                calrig,
                cell,
                RecordedBench(b, recorder),
                rec.area,
                area_source=_area_source(rec),
                **steps,
            )
        abort = None
    except RigdaqError as exc:
        abort = str(exc)
        raise
    finally:
        finish_recording(rd, recorder, abort)
    return rd, result, data


def bus_bench(
    calrig: CalibrationRig, interface: str | None = None, channel: str | None = None
) -> BenchChoice:
    """The calibration rig on its bus, in real time (on ``interface`` / ``channel`` where
    given, else the rig file's)."""
    from rigdaq.calibrate.busbench import BusBench

    first = calrig.can.bus(calrig.can.setpoint.bus)
    return BenchChoice(
        lambda sink: BusBench(calrig, interface=interface, channel=channel, sink=sink),
        virtual=False,
        bus=f"{interface or first.interface} {channel or first.channel}",
    )


def _step5(progress: Progress | None, text: str, written: bool) -> None:
    if progress is not None:
        what = "written, previous values kept in its history" if written else "dry run: not written"
        progress(f"step 5/5 record: {text} ({what})")


def _offline(
    calrig: CalibrationRig,
    cell: str,
    rec: CellCalibration,
    run: Path,
    dry_run: bool,
    report: ReportWriter | None,
    *,
    force: bool,
    repeat: int,
    progress: Progress | None,
) -> CellOutcome:
    bench = ReplayBench(run, calrig)
    if bench.cell != cell:
        raise CalibrationError(f"{run} is a calibration of {bench.cell}, not {cell}")
    result, data = run_procedure(
        calrig,
        cell,
        bench,
        rec.area,
        area_source=_area_source(rec),
        force=force,
        repeat=repeat,
        progress=progress,
    )
    check_modulus(calrig, cell, result.minimax, force)
    kept = None
    if not dry_run:
        refit = bench.run.path / f"refit-{dt.datetime.now(dt.UTC):%Y%m%d-%H%M%S-%f}"
        refit.mkdir()
        kept = _keep(refit, result, data, bench.run.id, calrig.reference_name, report)
    change, written = write_record(
        rec.path, result, bench.run.id, calrig.reference_name, dry_run=dry_run
    )
    _step5(progress, change.describe(), written)
    return CellOutcome(result, change, written, bench.run.path, kept)
