"""A bus log of another logger becomes a rigdaq run: the frames into an MCAP, then the HDF5 through
the same ``process`` path as every recorded run.

The run's metadata embeds the rig (file, DBC, calibrations) as a recorded run's does, plus an
``import`` record naming the log, its format and sha256. A log holds no rigdaq events, so the
run has no steps; ``tare`` (sample numbers [start, stop) of the ``/sample`` column) zeroes the
cells over a window of samples at rest, from ``stop`` on, as a recorded tare does.
"""

from __future__ import annotations

import hashlib
import itertools
import shutil
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from rigdaq import __version__
from rigdaq.bus.samples import SampleDecoder
from rigdaq.config import Rig
from rigdaq.errors import ConfigError, RecordingError
from rigdaq.interchange.log_blocks import LogBlock, LogDamage
from rigdaq.interchange.logs import log_format, read_log
from rigdaq.record.hdf5_read import read_dataset, reading
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.mcap_writer import FrameRecorder
from rigdaq.record.metadata import run_metadata
from rigdaq.record.process import ProcessResult, process_run
from rigdaq.record.run import RunDir, finish_file, new_run

__all__ = ["ImportResult", "import_log"]


@dataclass(frozen=True)
class ImportResult:
    """The run made from a log: its directory, frames per bus and direction, the processing,
    the frames of channels left out, and the parts of the log that could not be read
    (``damage``: the log was cut or damaged, the frames before are imported)."""

    run: RunDir
    frames: dict[str, int]
    processed: ProcessResult
    left_out: dict[str, int]
    """The log's channels left out (no ``--bus`` for them) -> their frames."""
    damage: tuple[LogDamage, ...] = ()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return "sha256:" + h.hexdigest()


class _BusMap:
    """Log channel -> rig bus, and the frames of every channel of the log.

    With ``--bus`` (``given``: channel -> bus) exactly the given channels are imported; every
    other channel is left out and its frames counted (``left_out``). Without it a channel goes
    to the bus whose configured channel it names, and a log of one channel to the only bus of a
    one-bus rig; a channel that neither places makes :meth:`check` refuse the log, naming every
    channel with its frames (so the log is read to its end first, in blocks, keeping nothing).
    """

    def __init__(self, rig: Rig, log: Path, given: Mapping[str, str]) -> None:
        names = [b.name for b in rig.can.buses]
        for bus in given.values():
            if bus not in names:
                raise ConfigError(log, "--bus", bus, f"a bus of the rig ({', '.join(names)})")
        self.log, self.given = log, dict(given)
        self.by_channel = {str(b.channel): b.name for b in rig.can.buses}
        self.only = names[0] if len(names) == 1 else None
        self.frames: dict[str, int] = {}
        """Every channel of the log read so far -> its frames."""
        self.left_out: dict[str, int] = {}
        """The channels left out (not given to ``--bus``) -> their frames."""

    @property
    def refused(self) -> bool:
        """Without ``--bus``: some channel is neither configured nor the one of a one-channel
        log on a one-bus rig (once true, true for the rest of the log)."""
        unknown = self.frames.keys() - self.by_channel.keys()
        return not self.given and bool(unknown) and (self.only is None or len(self.frames) > 1)

    def __call__(self, channel: str, frames: int) -> str | None:
        """The bus of ``channel``'s next ``frames`` frames (None: not written)."""
        self.frames[channel] = self.frames.get(channel, 0) + frames
        if self.given:
            if channel not in self.given:
                self.left_out[channel] = self.left_out.get(channel, 0) + frames
            return self.given.get(channel)
        if self.refused:
            return None  # refused by check() once the whole log is counted
        return self.by_channel.get(channel, self.only)

    def check(self) -> None:
        """Refuse, once the whole log is read, a log with a channel no rule placed or a
        ``--bus`` channel the log does not hold: ConfigError naming every channel."""
        absent = sorted(self.given.keys() - self.frames.keys())
        if self.refused or absent:
            names = sorted(self.frames, key=lambda c: (len(c), c))  # 2 before 10
            channels = ", ".join(f"{c} ({self.frames[c]} frames)" for c in names)
            raise ConfigError(
                self.log, "--bus", absent or sorted(self.frames.keys() - self.by_channel.keys()),
                "a --bus BUS=CHANNEL for each channel to import (the others are left out); "
                f"the log's channels: {channels}",
            )  # fmt: skip


def _first(blocks: Iterator[LogBlock], log: Path) -> tuple[LogBlock, Iterator[LogBlock]]:
    for b in blocks:
        if len(b.frames):
            return b, itertools.chain([b], blocks)
    raise RecordingError(f"{log} holds no CAN frames")


def import_log(
    log: str | Path,
    rig: Rig,
    root: str | Path = "recordings",
    *,
    buses: Mapping[str, str] | None = None,
    tare: tuple[int, int] | None = None,
) -> ImportResult:
    """Make a run under ``root`` from the bus log ``log`` recorded on ``rig``.

    ``buses`` maps the log's channel names (as python-can reads them: ``"0"`` for BLF channel 1,
    ``"can0"`` for candump, the bus number for MF4) to the rig's bus names; the channels it
    does not name are left out (counted in ``left_out`` and the ``import`` event). The run is
    a finished run in the log's time: it starts at the log's first frame, and its ``stop``
    event (exit status ``success``) and any ``tare`` event are at its last.

    Raises
    ------
    ConfigError
        The log's format is unknown, it is missing, a channel has no bus (without ``buses``:
        every channel is named with its frames), a channel of ``buses`` is not in the log, or
        the ``tare`` window is not within the run's samples (the new run is removed then).
    RecordingError
        The log holds no frames, or the run cannot be written (the new run is removed then).

    A log cut or damaged after some frames is imported up to there; ``damage`` says what was
    not read.
    """
    path = Path(log)
    fmt = log_format(path)
    bus_of = _BusMap(rig, path, buses or {})
    read = read_log(path)
    first, blocks = _first(read, path)
    rd = new_run(root)
    meta = run_metadata(
        rig,
        run_id=rd.id,
        start_ns=int(first.frames.t_ns[0]),
        extra={"import": {"path": str(path), "format": fmt, "sha256": _sha256(path),
                          "rigdaq": __version__}},
    )  # fmt: skip
    recorder = FrameRecorder(rd.mcap_partial, buses=[b.name for b in rig.can.buses], metadata=meta)
    try:
        counts, span = _put_frames(recorder, blocks, bus_of, int(first.frames.t_ns[0]))
        bus_of.check()
        _put_events(recorder, span, path, fmt, counts, bus_of.left_out, read.damage, tare)
        # The first block is not always the log's first frame (blocks are per channel): the
        # run record again, with the start found (a run's metadata is the last of each name).
        recorder.close(metadata={"run": {**meta["run"], "start_ns": str(span[0])}})
    except BaseException as exc:
        recorder.abandon()
        shutil.rmtree(rd.path, ignore_errors=True)
        if isinstance(exc, RecordingError) and recorder.failed:  # a frame the writer refused
            raise RecordingError(f"{path}: {exc}") from exc
        raise
    finish_file(rd.mcap_partial)
    processed = _processed(rd, rig, path, tare)
    return ImportResult(rd, counts, processed, dict(bus_of.left_out), tuple(read.damage))


def _put_frames(
    recorder: FrameRecorder, blocks: Iterator[LogBlock], bus_of: _BusMap, start_ns: int
) -> tuple[dict[str, int], list[int]]:
    """Every block's frames to the recorder under its bus and direction (those of channels left
    out skipped): the frames written per "BUS DIRECTION", and the log's first and last frame
    time [ns] (from ``start_ns``, the first block's first)."""
    counts: dict[str, int] = {}
    span = [start_ns] * 2
    for block in blocks:
        if len(block.frames):
            span = [min(span[0], int(block.frames.t_ns.min())),
                    max(span[1], int(block.frames.t_ns.max()))]  # fmt: skip
        bus = bus_of(block.channel, len(block.frames))
        if bus is None:
            continue
        direction = "tx" if block.tx else "rx"
        recorder.wait_room(len(block.frames))
        if not recorder.put_frames(bus, block.frames, direction):
            recorder.check()
        key = f"{bus} {direction}"
        counts[key] = counts.get(key, 0) + len(block.frames)
    return counts, span


def _put_events(
    recorder: FrameRecorder,
    span: list[int],
    path: Path,
    fmt: str,
    counts: dict[str, int],
    left_out: dict[str, int],
    damage: list[LogDamage],
    tare: tuple[int, int] | None,
) -> None:
    """The run's events in the log's time: ``import`` at its first frame, ``tare`` (where asked)
    and ``stop`` at its last, stopped as a recorded run stops (its events never carry the
    import's wall clock)."""
    recorder.put_event(
        "import", f"imported {path.name} ({fmt})", t_ns=span[0],
        frames=counts, left_out=left_out,
        damage=[d.describe() for d in damage],
    )  # fmt: skip
    if tare is not None:
        recorder.put_event(
            "tare", "cells zeroed (import --tare)", t_ns=span[1],
            sample_start=tare[0], sample_stop=tare[1], applies_from=tare[1],
        )  # fmt: skip
    recorder.put_event(
        "stop", "run success", t_ns=span[1],
        exit_status="success", steps_done=0,
        reason=f"imported {path.name}" + (" (cut or damaged: DATA LOST)" * bool(damage)),
    )  # fmt: skip


def _processed(rd: RunDir, rig: Rig, log: Path, tare: tuple[int, int] | None) -> ProcessResult:
    """The run processed into its HDF5, a ``tare`` window checked within its samples (a window
    before the first sample fails the processing: checked then against the frames)."""
    try:
        processed = process_run(rd.path)
    except RecordingError:
        if tare is not None:
            _check_tare(rd, rig, log, tare, None)
        raise
    if tare is not None:
        _check_tare(rd, rig, log, tare, processed)
    return processed


def _decoded_range(rd: RunDir, rig: Rig) -> tuple[int, int] | None:
    """The first and last sample number the run's frames decode to (None: no samples)."""
    decoder = SampleDecoder(rig.can)
    runs = McapRunReader(rd.mcap).frame_runs(("rx",))
    blocks = [decoder.process({r.bus: r.frames}).sample for r in runs] + [decoder.flush().sample]
    numbers = [int(n) for b in blocks if len(b) for n in (b.min(), b.max())]
    return (min(numbers), max(numbers)) if numbers else None


def _check_tare(
    rd: RunDir, rig: Rig, log: Path, tare: tuple[int, int], processed: ProcessResult | None
) -> None:
    """Refuse (removing the new run) a ``--tare`` window not wholly within the run's samples,
    those of its HDF5 (``processed``) or, where its processing failed, of its frames."""
    if processed is None:
        span = _decoded_range(rd, rig)
    else:
        with reading(processed.path, "sample") as f:
            sample = read_dataset(f, "sample")
            span = (int(sample[0]), int(sample[-1])) if len(sample) else None
    if span is not None and span[0] <= tare[0] and tare[1] <= span[1] + 1:
        return
    shutil.rmtree(rd.path, ignore_errors=True)
    expected = (
        "a window START:STOP of samples, and the import holds none"
        if span is None
        else f"a window START:STOP within the import's samples {span[0]}:{span[1] + 1}"
    )
    raise ConfigError(log, "--tare", f"{tare[0]}:{tare[1]}", expected)
