"""Calibration runs recorded like any other run, and recorded runs replayed for ``--from``.

A calibration run is a run directory (:func:`rigdaq.record.run.new_run`) with ``run.mcap``:
every FORCE_SETPOINT frame sent (``/can/cal/tx``) and every frame received (``/can/cal/rx``),
the events ``step_start`` / ``step_end`` of each phase (index, name, type = kind) and one
``calibration_phase`` event per phase (name, phase_kind, sample_start, sample_stop), and metadata:
``run``, ``calrig`` (the calibration rig file, embedded with its sha256), ``dbc/<bus>``,
``calibration/<CELL>`` (the record before the calibration, when there was one), ``session``
(cell, virtual, fault, sample rate, reference, and ``bus``: interface and channel of a hardware
session) and ``software``. A refused cell ends with an ``abort``
event; the file is finished either way. :class:`ReplayBench` reads the frames back
(:class:`~rigdaq.record.mcap_reader.McapRunReader`), decodes them with
:class:`~rigdaq.bus.samples.SampleDecoder` and hands each phase to the same procedure.
"""

from __future__ import annotations

import platform
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rigdaq import __version__
from rigdaq.bus.samples import SampleDecoder
from rigdaq.calibrate.bench import phase_data, reference_overload_column
from rigdaq.calibrate.phases import Phase, PhaseData
from rigdaq.canmodel.frames import Frames
from rigdaq.config.calrig import CalibrationRig
from rigdaq.errors import CalibrationError, RecordingError
from rigdaq.record.mcap_reader import McapRunReader, read_events, read_metadata
from rigdaq.record.mcap_writer import FrameRecorder
from rigdaq.record.run import RunDir, finish_file, new_run, open_run

PHASE_EVENT = "calibration_phase"


def session_metadata(
    calrig: CalibrationRig,
    cell: str,
    run_id: str,
    *,
    record: Path | None,
    virtual: bool,
    fault: str | None,
    bus: str = "",
) -> dict[str, dict[str, str]]:
    """The metadata records of a calibration run (see the module docstring)."""
    import numpy

    from rigdaq.canmodel.dbc import read_dbc_text
    from rigdaq.record.metadata import file_record

    out = {
        "run": {"id": run_id, "kind": "calibration"},
        "calrig": {"name": calrig.name, **file_record(calrig.path, "yaml")},
    }
    for b in calrig.can.buses:
        out[f"dbc/{b.name}"] = file_record(b.dbc, read=read_dbc_text)  # cp1252 too
    if record is not None and record.exists():
        out[f"calibration/{cell}"] = file_record(record, "yaml")
    out["session"] = {
        "cell": cell,
        "virtual": str(virtual).lower(),
        "fault": fault or "",
        "sample_rate": repr(calrig.can.sample_rate),
        "reference": calrig.reference_name,
        "bus": bus,
    }
    out["software"] = {
        "rigdaq": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": numpy.__version__,
    }
    return out


class RecordedBench:
    """A bench whose phases and frames go into a run's MCAP (wraps a virtual bench)."""

    def __init__(self, bench: Any, recorder: FrameRecorder) -> None:
        self.bench, self.recorder = bench, recorder
        self.rate = bench.rate
        self.index = 0

    def drive(self, phase: Phase) -> PhaseData:
        rec = self.recorder
        rec.put_event("step_start", phase.name, index=self.index, name=phase.name, type=phase.kind)
        data = self.bench.drive(phase)
        rec.put_event(
            PHASE_EVENT,
            phase.name,
            name=phase.name,
            phase_kind=phase.kind,
            sample_start=int(data.sample[0]),
            sample_stop=int(data.sample[-1]) + 1,
        )
        rec.put_event("step_end", phase.name, index=self.index, status="done", reason="")
        rec.check()
        self.index += 1
        return data


def open_recording(
    root: Path, calrig: CalibrationRig, metadata: Mapping[str, Mapping[str, str]]
) -> tuple[RunDir, FrameRecorder]:
    """A new run directory and its recorder (``run.mcap.partial``)."""
    rd = new_run(root)
    meta = {k: dict(v) for k, v in metadata.items()}
    meta["run"]["id"] = rd.id
    buses = tuple(b.name for b in calrig.can.buses)
    return rd, FrameRecorder(rd.mcap_partial, buses=buses, metadata=meta)


def finish_recording(rd: RunDir, recorder: FrameRecorder, abort: str | None) -> None:
    """Close the recorder (an ``abort`` event first if refused) and finish the file."""
    if abort is not None:
        recorder.put_event("abort", abort, reason=abort)
    recorder.close()
    finish_file(rd.mcap_partial)


class ReplayBench:
    """The phases of a recorded calibration run, in order, decoded from its frames.

    ``drive(phase)`` returns the recorded samples of the next recorded phase, which must have
    the same name and commanded length; a recording that ends first is refused.
    """

    def __init__(self, run: str | Path, calrig: CalibrationRig) -> None:
        self.run = open_run(run)
        path = self.run.source_mcap
        self.metadata = read_metadata(path)
        if self.metadata.get("run", {}).get("kind") != "calibration":
            raise RecordingError(f"{run} is not a calibration run (no run.kind = calibration)")
        self.cell = self.metadata["session"]["cell"]
        self.rate = float(self.metadata["session"]["sample_rate"])
        if self.rate != calrig.can.sample_rate:
            raise CalibrationError(
                f"{run} was recorded at {self.rate:g} Hz, {calrig.path} says "
                f"{calrig.can.sample_rate:g} Hz"
            )
        self.phases = [e["data"] for e in read_events(path) if e["kind"] == PHASE_EVENT]
        self.samples = self._decode(path, calrig)
        self.overload_column = reference_overload_column(calrig.can)
        self.next = 0

    @staticmethod
    def _decode(path: Path, calrig: CalibrationRig) -> Any:
        frames = [fr.frames for fr in McapRunReader(path).frame_runs(("rx",))]
        bus = calrig.can.setpoint.bus
        dec = SampleDecoder(calrig.can)
        return dec.process({bus: Frames.concatenate(frames)}, flush=True)

    def drive(self, phase: Phase) -> PhaseData:
        if self.next >= len(self.phases):
            raise CalibrationError(
                f"{self.run.path}: the recording ends before phase {phase.name} "
                "(a different procedure, or a run that was refused)"
            )
        rec = self.phases[self.next]
        self.next += 1
        n = rec["sample_stop"] - rec["sample_start"]
        if rec["name"] != phase.name or n != phase.command.size:
            raise CalibrationError(
                f"{self.run.path}: recorded phase {rec['name']} ({n} samples) where the "
                f"procedure runs {phase.name} ({phase.command.size} samples)"
            )
        s = self.samples
        sel = (s.sample >= rec["sample_start"]) & (s.sample < rec["sample_stop"])
        block = type(s)(
            s.sample[sel],
            s.counter[sel],
            s.arrival[sel],
            s.complete[sel],
            {k: v[sel] for k, v in s.values.items()},
        )
        if len(block) != n:
            raise CalibrationError(f"{self.run.path}: phase {phase.name} lost samples")
        return phase_data(phase, block, self.overload_column)


def save_data(path: Path, result: Any, data: Any) -> Path:
    """``calibration.npz``: the calibration history's samples and the shakedown offsets.

    Arrays: ``reference`` [N], ``strain`` [-], ``cell_force`` [N] (minimax E), ``lstsq_force``
    [N], ``shakedown_cycles``, ``shakedown_offsets`` [N], ``check_offsets`` [N]; scalars
    ``youngs_modulus`` [Pa] (minimax), ``lstsq_modulus`` [Pa], ``area`` [m^2].
    """
    sd = np.array(result.shakedown, dtype=float).reshape(-1, 2)
    with open(path, "xb") as f:
        np.savez(
            f,
            reference=data.reference,
            strain=data.strain,
            cell_force=data.cell_force,
            lstsq_force=data.lstsq_force,
            shakedown_cycles=sd[:, 0].astype(int),
            shakedown_offsets=sd[:, 1],
            check_offsets=np.array(result.check_offsets),
            youngs_modulus=result.youngs_modulus,
            lstsq_modulus=result.lstsq.youngs_modulus,
            area=result.area,
        )
    return path
