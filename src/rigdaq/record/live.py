"""One live recording: run directory, MCAP frame recorder, HDF5 run file and conversion.

:class:`LiveRecording` takes one call per acquisition poll; it keeps the MCAP (source of
truth) and the HDF5 (derived) consistent with what ``rigdaq process`` would derive from the MCAP
later. The runner converts each poll once and hands the result to :meth:`LiveRecording.write`
(its recording subscriber, :class:`rigdaq.sequence.subscribers.RecordingSubscriber`), and its
tares to :meth:`LiveRecording.tared`; a caller with raw samples only uses :meth:`add` and
:meth:`tare`, which convert with the recording's own :class:`Conversion`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.pipeline import ConvertedBlock, converter_for
from rigdaq.canmodel.frames import Frames, nanoseconds
from rigdaq.config import Rig
from rigdaq.errors import RecordingError
from rigdaq.loadcell.sixaxis import LOAD_ORDER
from rigdaq.record.hdf5 import RunFile
from rigdaq.record.mcap_writer import FrameInput, FrameRecorder, RecorderStats
from rigdaq.record.metadata import run_metadata
from rigdaq.record.process import Conversion
from rigdaq.record.run import RunDir, finish_file, new_run

__all__ = ["LiveRecording"]


class LiveRecording:
    """Record a run live.

    Parameters
    ----------
    rig : Rig
        The rig (its file, DBC and calibrations are embedded in the metadata).
    columns : sequence of str
        The acquisition's sample columns (``Acquisition.columns``).
    root : path
        Recordings directory; a new run directory is created under it.
    sequence, signals : str or Path, optional
        Sequence and signal-library text (or files) to embed.
    recorder_options : mapping, optional
        Keyword arguments for :class:`FrameRecorder` (chunk_size, flush_interval, ...).
    """

    def __init__(
        self,
        rig: Rig,
        columns: Sequence[str],
        root: str | Path = "recordings",
        *,
        sequence: str | Path | None = None,
        signals: str | Path | None = None,
        recorder_options: Mapping[str, Any] | None = None,
    ) -> None:
        self.rig = rig
        self.run: RunDir = new_run(root)
        self.start_ns = time.time_ns()
        self.metadata = run_metadata(
            rig, run_id=self.run.id, start_ns=self.start_ns, sequence=sequence, signals=signals
        )
        self.recorder = FrameRecorder(
            self.run.mcap_partial,
            buses=[b.name for b in rig.can.buses],
            metadata=self.metadata,
            **dict(recorder_options or {}),
        )
        try:
            self.run_file = RunFile(
                self.run.hdf5_partial,
                cells=rig.cells,
                loadcells=[lc.name for lc in rig.loadcells],
                sample_rate=rig.can.sample_rate,
                metadata=self.metadata,
            )
        except RecordingError:
            self.recorder.abandon()
            raise
        self.columns = tuple(columns)
        self._conversion: Conversion | None = None
        self.events: list[dict[str, Any]] = []
        self.tares: list[dict[str, Any]] = []

    @property
    def conversion(self) -> Conversion:
        """The recording's own conversion, made on first use by :meth:`add` or :meth:`tare`
        (a run converts in its data path and hands the result to :meth:`write`)."""
        if self._conversion is None:
            self._conversion = Conversion(converter_for(self.rig), self.columns)
        return self._conversion

    def add(self, frames: Mapping[str, Frames], samples: SampleBlock) -> list[ConvertedBlock]:
        """Convert one poll's samples with the recording's own conversion, then :meth:`write`
        the poll; returns the converted blocks."""
        self.recorder.check()
        out = self.conversion.push(samples)
        self.write(frames, samples, ConvertedBlock.concatenate(out) if out else None)
        return out

    def write(
        self,
        frames: Mapping[str, Frames],
        samples: SampleBlock,
        converted: ConvertedBlock | None,
    ) -> None:
        """Record one poll: the raw frames of each bus, the samples decoded from them and their
        conversion (row for row; None without samples) as HDF5 rows and display columns.

        Raises RecordingError if the MCAP writer has failed (disk full): stop the run.
        """
        self.recorder.check()
        for bus, block in frames.items():
            self.recorder.put_frames(bus, block)
        if converted is not None and len(samples):
            self.run_file.append(samples, converted)
            self.recorder.put_samples(nanoseconds(samples.arrival), self._display(converted))

    @staticmethod
    def _display(c: ConvertedBlock) -> dict[str, np.ndarray]:
        cols = {"displacement": c.displacement, "actuator_force": c.actuator_force}
        cols.update({cell: c.force[:, i] for i, cell in enumerate(c.cells)})
        for name, loads in c.loads.items():
            for k, col in enumerate(LOAD_ORDER):
                cols[f"{name}.{col}"] = loads[:, k]
        return cols

    def sent(self, bus: str, frames: FrameInput) -> None:
        """Record frames sent on ``bus`` (setpoints)."""
        self.recorder.put_sent(bus, frames)

    def event(self, kind: str, message: str = "", **data: Any) -> None:
        """Record a run event (also kept for the HDF5 step table)."""
        t = time.time_ns()
        self.events.append({"t_ns": t, "kind": kind, "message": message, "data": data})
        self.recorder.put_event(kind, message, t_ns=t, **data)

    def step_start(self, index: int, name: str, type: str, sample: int | None = None) -> None:
        """A step begins (``sample``: the first sample number it commands, if known)."""
        extra = {} if sample is None else {"sample": int(sample)}
        self.event("step_start", f"step {index} {name}", index=index, name=name, type=type, **extra)

    def step_end(
        self, index: int, status: str = "done", reason: str = "", sample: int | None = None
    ) -> None:
        """A step ends (status done, aborted, ...; ``sample``: its last sample number)."""
        extra = {} if sample is None else {"sample": int(sample)}
        self.event(
            "step_end", f"step {index} {status}", index=index, status=status, reason=reason, **extra
        )

    def tare(self, sample_start: int, sample_stop: int) -> list[float]:
        """Tare the cells over samples [start, stop) already added; offsets [N] per cell."""
        fields = self.conversion.tare(sample_start, sample_stop)
        self.tared(fields)
        return list(fields["offsets"])

    def tared(self, fields: Mapping[str, Any]) -> None:
        """Record a tare (``Conversion.tare``'s fields): its ``tare`` event and ``/tare`` row."""
        self.tares.append(dict(fields))
        self.event("tare", "cells zeroed", **fields)

    def check(self) -> None:
        """Raise RecordingError if the MCAP writer has failed."""
        self.recorder.check()

    def stats(self) -> RecorderStats:
        """The recorder's counts (frames written and lost)."""
        return self.recorder.stats()

    def finish(self, link_health: Mapping[str, Any] | None = None) -> RunDir:
        """Close both files with the link-health record and rename them from ``*.partial``.

        Raises
        ------
        RecordingError
            A file could not be finished (the MCAP stays ``.partial``: run ``rigdaq recover``).
        """
        health = dict(link_health or {})
        errors: list[str] = []
        try:
            self.recorder.close({"link_health": {"json": json.dumps(health, sort_keys=True)}})
        except RecordingError as exc:
            errors.append(str(exc))
        try:
            self.run_file.close(events=self.events, tares=self.tares, link_health=health)
        except RecordingError as exc:
            errors.append(str(exc))
        if errors:
            raise RecordingError("; ".join(errors))
        finish_file(self.run.mcap_partial)
        finish_file(self.run.hdf5_partial)
        return self.run
