"""Samples to the HDF5 run file, live and from the MCAP: one conversion path for both.

:class:`Conversion` is what the live run and :func:`process_run` share: aligned samples in,
cell forces and 6clc loads out (``rigdaq.bus.pipeline.Converter``), rows appended to a
:class:`~rigdaq.record.hdf5.RunFile`, tares taken over a window of sample numbers and applied
from a given sample on. Because re-processing replays the recorded frames through the same
decoder, aligner and conversion, the same calibration reproduces the live file's data exactly;
another calibration changes only what depends on it (strain stays, forces, loads and the
6clc spring force change; ratios, displacement and actuator force stay).
"""

from __future__ import annotations

import datetime as dt
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.pipeline import ConvertedBlock, Converter, converter_for
from rigdaq.bus.samples import SampleDecoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config import Rig
from rigdaq.config._reader import read_text
from rigdaq.errors import RecordingError
from rigdaq.record.hdf5 import RunFile
from rigdaq.record.losses import Losses, recovered_damage
from rigdaq.record.mcap_reader import McapRunReader, read_events_counted, read_metadata
from rigdaq.record.mcap_records import Damage
from rigdaq.record.message_runs import FrameNumbers
from rigdaq.record.metadata import rebuild_rig, sha256_text
from rigdaq.record.run import HDF5_NAME, PARTIAL, finish_file, open_run

__all__ = ["Conversion", "ProcessResult", "process_run"]


def _select(blocks: Sequence[SampleBlock], columns: Sequence[str], lo: int, hi: int) -> SampleBlock:
    whole = SampleBlock.concatenate(list(blocks), columns)
    return whole.take((whole.sample >= lo) & (whole.sample < hi))


class Conversion:
    """Convert aligned samples block by block into a run file, with tares by sample number.

    Parameters
    ----------
    converter : Converter
        The rig's converter (:func:`converter_for`).
    columns : sequence of str
        The sample columns (``SampleDecoder.columns``).
    run_file : RunFile, optional
        Where rows go (none: convert only).
    tares : sequence of mapping, optional
        Tares to replay (re-processing): {sample_start, sample_stop, applies_from}.
    keep_samples : int
        Recent samples kept for a tare window (60 s at 500 Hz by default).

    Notes
    -----
    Live: push every SampleBlock; after the tare window's samples were pushed, call
    :meth:`tare` with its sample numbers and record the returned dict as a ``tare`` event
    (``FrameRecorder.put_event("tare", **fields)``). Offsets are the mean un-zeroed cell force
    over the window (``Converter.tare``) and apply to every sample pushed afterwards.
    """

    def __init__(
        self,
        converter: Converter,
        columns: Sequence[str],
        run_file: RunFile | None = None,
        *,
        tares: Sequence[Mapping[str, Any]] = (),
        keep_samples: int = 30000,
    ) -> None:
        self.converter = converter
        self.columns = tuple(columns)
        self.run_file = run_file
        self.keep_samples = keep_samples
        self.pending = sorted(tares, key=lambda t: int(t["applies_from"]))
        self.tares: list[dict[str, Any]] = []
        self._recent: list[SampleBlock] = []
        self._recent_n = 0
        self.last_sample: int | None = None

    def _remember(self, samples: SampleBlock) -> None:
        self._recent.append(samples)
        self._recent_n += len(samples)
        while self._recent and self._recent_n - len(self._recent[0]) >= self.keep_samples:
            self._recent_n -= len(self._recent.pop(0))

    def _convert(self, samples: SampleBlock) -> ConvertedBlock:
        conv = self.converter.convert(samples)
        if self.run_file is not None:
            self.run_file.append(samples, conv)
        self._remember(samples)
        if len(samples):
            self.last_sample = int(samples.sample[-1])
        return conv

    def push(self, samples: SampleBlock) -> list[ConvertedBlock]:
        """Convert (and write) a block; replayed tares are applied at their sample."""
        out = []
        rest = samples
        while self.pending and len(rest):
            at = int(self.pending[0]["applies_from"])
            before = rest.sample < at
            if before.all():
                break
            if before.any():
                out.append(self._convert(rest.take(before)))
            t = self.pending.pop(0)
            self.tare(int(t["sample_start"]), int(t["sample_stop"]), applies_from=at)
            rest = rest.take(~before)
        if len(rest):
            out.append(self._convert(rest))
        return out

    def mean_raw(self, sample_start: int, sample_stop: int) -> np.ndarray:
        """Mean un-zeroed cell force [N] per cell over samples [start, stop) already pushed
        (the zero checks before and after each signal; the tare itself is not changed)."""
        window = _select(self._recent, self.columns, sample_start, sample_stop)
        if len(window) == 0:
            raise RecordingError(f"window [{sample_start}, {sample_stop}) not in kept samples")
        _, _, force = self.converter.forces(window)
        return np.asarray(np.nanmean(force, axis=0))

    def tare(
        self, sample_start: int, sample_stop: int, *, applies_from: int | None = None
    ) -> dict[str, Any]:
        """Tare over samples [start, stop) already pushed; returns the ``tare`` event fields.

        Raises
        ------
        RecordingError
            The window is no longer (or not yet) in the kept samples.
        """
        window = _select(self._recent, self.columns, sample_start, sample_stop)
        if len(window) == 0:
            raise RecordingError(f"tare window [{sample_start}, {sample_stop}) not in kept samples")
        offsets = self.converter.tare(window)
        nxt = (self.last_sample + 1) if self.last_sample is not None else sample_stop
        fields = {
            "sample_start": int(sample_start),
            "sample_stop": int(sample_stop),
            "applies_from": int(nxt if applies_from is None else applies_from),
            "offsets": [float(v) for v in offsets],
            "cells": list(self.converter.cells),
        }
        self.tares.append(fields)
        return fields


def zero_windows(events: Sequence[Mapping[str, Any]]) -> list[tuple[str, str, int, int]]:
    """(signal, "before" or "after", first, stop) sample window of every finished zero check:
    the step's samples without their first fifth (settling), as the runner measured them."""
    starts = {e["data"]["index"]: e["data"] for e in events if e["kind"] == "step_start"}
    out = []
    for e in events:
        end = e["data"]
        start = starts.get(end.get("index")) if e["kind"] == "step_end" else None
        if start is None or start.get("type") != "zero-check" or end.get("status") != "done":
            continue
        if "sample" not in start or "sample" not in end:
            continue
        lo, hi = int(start["sample"]), int(end["sample"]) + 1
        words = str(start["name"]).split()
        out.append((words[-1], words[2], lo + (hi - lo) // 5, hi))
    return out


class ZeroDrift:
    """Recomputes the zero drift of every signal with the calibration being applied."""

    def __init__(self, events: Sequence[Mapping[str, Any]], cells: Sequence[str]) -> None:
        self.pending = zero_windows(events)
        self.cells = tuple(cells)
        self.raw: dict[str, dict[str, np.ndarray]] = {}
        self.entries: list[dict[str, Any]] = []

    def update(self, conv: Conversion) -> None:
        """Measure every zero check whose window has been pushed completely."""
        last = conv.last_sample
        while self.pending and last is not None and self.pending[0][3] <= last + 1:
            signal, when, lo, hi = self.pending.pop(0)
            z = self.raw.setdefault(signal, {})
            z[when] = conv.mean_raw(lo, hi)
            if "before" in z and "after" in z:
                drift = {
                    c: float(a - b)
                    for c, a, b in zip(self.cells, z["after"], z["before"], strict=True)
                }
                self.entries.append(
                    {"signal": signal, "drift": drift, "max_abs": max(map(abs, drift.values()))}
                )
                del self.raw[signal]

    def events(self, events: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
        """The recorded events with their ``zero_drift`` ones replaced by the recomputed."""
        kept = [e for e in events if e["kind"] != "zero_drift"]
        return kept + [
            {"t_ns": 0, "kind": "zero_drift", "message": f"zero drift over signal {d['signal']}",
             "data": d}
            for d in self.entries
        ]  # fmt: skip


@dataclass(frozen=True)
class ProcessResult:
    """What :func:`process_run` wrote: the file, rows, frames read, the link health and what
    reading the MCAP lost (damaged chunks skipped, frame sequence gaps)."""

    path: Path
    rows: int
    frames: int
    truncated_source: bool
    link_health: dict[str, Any]
    losses: Losses


def _blocks(
    reader: McapRunReader, bus_names: Sequence[str], size: int, losses: Losses
) -> Iterator[dict[str, Frames]]:
    pend: dict[str, list[Frames]] = {b: [] for b in bus_names}
    count = 0
    # The sent frames (tx) are checked for gaps too (a damaged chunk may hold only those),
    # from their sequence numbers: they are never decoded.
    for run in reader.can_runs(directions=("rx", "tx"), decode=("rx",)):
        if run.bus not in pend:
            continue
        if isinstance(run, FrameNumbers):
            losses.add(run.topic, run.sequence, run.log_time)
            continue
        losses.add(run.topic, run.sequence, run.frames.t_ns)
        pend[run.bus].append(run.frames)
        count += len(run.frames)
        if count >= size:
            yield {b: Frames.concatenate(v) for b, v in pend.items() if v}
            pend = {b: [] for b in bus_names}
            count = 0
    if count:
        yield {b: Frames.concatenate(v) for b, v in pend.items() if v}


def _output(run_dir: Path, meta_cal: str) -> Path:
    default = run_dir / HDF5_NAME
    if not default.exists() and not (run_dir / (HDF5_NAME + PARTIAL)).exists():
        return default.with_name(HDF5_NAME + PARTIAL)
    out = run_dir / "processed"
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise RecordingError(f"{out} is not a directory of the run: refused to write there")
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%d-%H%M%S")
    for k in range(100):
        p = out / f"{stamp}-{meta_cal[7:15]}{f'-{k}' if k else ''}.h5{PARTIAL}"
        if not p.exists() and not p.with_suffix("").exists():
            return p
    raise RecordingError(f"no free output name under {out}")


def _metadata(
    meta: dict[str, dict[str, str]], rig: Rig, source_name: str, calibration: Path | None
) -> dict[str, dict[str, str]]:
    out = {k: v for k, v in meta.items() if not (calibration and k.startswith("calibration/"))}
    if calibration is not None:
        for cell, cal in sorted(rig.calibrations.items()):
            out[f"calibration/{cell}"] = {
                "path": str(cal.path),
                "sha256": cal.sha256,
                "yaml": read_text(cal.path),
            }
    cal_hash = sha256_text(
        "".join(
            str(v.get("sha256", "")) for k, v in sorted(out.items()) if k.startswith("calibration/")
        )
    )
    out["processing"] = {
        "source": source_name,
        "calibration_dir": str(calibration or "recorded"),
        "calibration_sha256": cal_hash,
        "processed_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }
    return out


def _convert(
    src: Path,
    rig: Rig,
    rf: RunFile,
    events: list[dict[str, Any]],
    known: list[Damage],
    block_frames: int,
) -> ProcessResult:
    """Stream the MCAP's frames through decoder and conversion into ``rf``; ``known``: damage
    found before (a recovery's, unreadable events)."""
    decoder = SampleDecoder(rig.can)
    tares = [e["data"] for e in events if e["kind"] == "tare"]
    conv = Conversion(converter_for(rig), decoder.columns, rf, tares=tares)
    zero = ZeroDrift(events, rig.cells)
    reader = McapRunReader(src)
    losses = Losses()
    frames = 0
    try:
        for block in _blocks(reader, [b.name for b in rig.can.buses], block_frames, losses):
            frames += sum(len(f) for f in block.values())
            conv.push(decoder.process(block))
            zero.update(conv)
        conv.push(decoder.flush())
        zero.update(conv)
    finally:
        losses.damage = known + reader.damage
        health = decoder.health.snapshot()
        rf.close(
            events=zero.events(events),
            tares=conv.tares,
            link_health=health,
            losses=losses.as_dict(),
        )
    return ProcessResult(rf.path, rf.rows, frames, reader.truncated, health, losses)


def process_mcap(
    src: Path,
    run_dir: Path,
    target: Path | None,
    *,
    calibration_dir: str | Path | None = None,
    source_name: str | None = None,
    block_frames: int = 1 << 17,
) -> ProcessResult:
    """Derive an HDF5 run file from the MCAP ``src`` into the new file ``target``.

    ``target`` None picks a free name in ``run_dir`` (:func:`process_run`'s rule). On any
    failure the half-written target is removed, so the run is left as it was.
    """
    meta = read_metadata(src)
    events, skipped = read_events_counted(src)
    lost = recovered_damage(meta)
    if skipped:  # a damaged tare or step event changes what is derived: never silently
        lost.append(Damage(0, 0, f"{skipped} event records unreadable, skipped"))
    cal = Path(calibration_dir).resolve() if calibration_dir else None
    with tempfile.TemporaryDirectory(prefix="rigdaq-process-") as tmp:
        rig = rebuild_rig(meta, Path(tmp), cal, source=src)
        out_meta = _metadata(meta, rig, source_name or src.name, cal)
        if target is None:
            target = _output(run_dir, out_meta["processing"]["calibration_sha256"])
        made_dir = not target.parent.exists()
        target.parent.mkdir(exist_ok=True)
        try:
            rf = RunFile(
                target,
                cells=rig.cells,
                loadcells=[lc.name for lc in rig.loadcells],
                sample_rate=rig.can.sample_rate,
                metadata=out_meta,
            )
            return _convert(src, rig, rf, events, lost, block_frames)
        except BaseException:
            target.unlink(missing_ok=True)
            if made_dir:
                target.parent.rmdir()
            raise


def process_run(
    run: str | Path,
    calibration_dir: str | Path | None = None,
    *,
    block_frames: int = 1 << 17,
) -> ProcessResult:
    """Re-derive a run's HDF5 file from its MCAP, streaming.

    Output: ``run.h5`` if the run has none (after recovery), else
    ``processed/<UTC time>-<calibration hash>.h5``; never an existing file. It is written as
    ``*.partial`` and renamed when complete; a failure removes the partial file, leaving the
    run as it was. With ``calibration_dir`` the cells' calibrations are read from there instead
    of the recorded ones (the rig, DBC and sequence always come from the recording). Damaged
    chunks of the MCAP are skipped and reported in ``losses`` and the file's ``/damage``.
    ``/zero_drift`` is recomputed from the zero checks' sample windows with the calibration
    applied.

    Raises
    ------
    RecordingError
        The run or its metadata is unreadable, or the output cannot be written.
    """
    rd = open_run(run)
    res = process_mcap(
        rd.source_mcap, rd.path, None, calibration_dir=calibration_dir, block_frames=block_frames
    )
    try:
        final = finish_file(res.path)
    except RecordingError:
        res.path.unlink(missing_ok=True)
        raise
    return replace(res, path=final)
