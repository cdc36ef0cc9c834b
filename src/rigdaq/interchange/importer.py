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
from rigdaq.config import Rig
from rigdaq.errors import ConfigError, RecordingError
from rigdaq.interchange.logs import LogBlock, LogDamage, log_format, read_log
from rigdaq.record.mcap_writer import FrameRecorder
from rigdaq.record.metadata import run_metadata
from rigdaq.record.process import ProcessResult, process_run
from rigdaq.record.run import RunDir, finish_file, new_run

__all__ = ["ImportResult", "import_log"]


@dataclass(frozen=True)
class ImportResult:
    """The run made from a log: its directory, frames per bus and direction, the processing,
    and the parts of the log that could not be read (``damage``: the log was cut or damaged,
    the frames before are imported)."""

    run: RunDir
    frames: dict[str, int]
    processed: ProcessResult
    damage: tuple[LogDamage, ...] = ()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return "sha256:" + h.hexdigest()


class _BusMap:
    """Log channel -> rig bus: ``--bus BUS=CHANNEL`` first, then a bus whose configured channel
    the log names, then the only bus of a one-bus rig (for a log of one channel)."""

    def __init__(self, rig: Rig, log: Path, given: Mapping[str, str]) -> None:
        names = [b.name for b in rig.can.buses]
        for bus in given.values():
            if bus not in names:
                raise ConfigError(log, "--bus", bus, f"a bus of the rig ({', '.join(names)})")
        self.log, self.given = log, dict(given)
        self.by_channel = {str(b.channel): b.name for b in rig.can.buses}
        self.only = names[0] if len(names) == 1 else None
        self.seen: set[str] = set()

    def __call__(self, channel: str) -> str:
        if channel in self.given:
            return self.given[channel]
        if channel in self.by_channel:
            return self.by_channel[channel]
        self.seen.add(channel)
        if self.only is None or len(self.seen) > 1:
            raise ConfigError(
                self.log, "--bus", sorted(self.seen),
                "a --bus BUS=CHANNEL for each channel of the log",
            )  # fmt: skip
        return self.only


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
    ``"can0"`` for candump, the bus number for MF4) to the rig's bus names.

    Raises
    ------
    ConfigError
        The log's format is unknown, it is missing, or a channel has no bus.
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
    counts: dict[str, int] = {}
    try:
        for block in blocks:
            bus = bus_of(block.channel)
            direction = "tx" if block.tx else "rx"
            recorder.wait_room(len(block.frames))
            if not recorder.put_frames(bus, block.frames, direction):
                recorder.check()
            key = f"{bus} {direction}"
            counts[key] = counts.get(key, 0) + len(block.frames)
        if tare is not None:
            recorder.put_event(
                "tare", "cells zeroed (import --tare)",
                sample_start=tare[0], sample_stop=tare[1], applies_from=tare[1],
            )  # fmt: skip
        recorder.put_event("import", f"imported {path.name} ({fmt})", frames=counts)
        recorder.close()
    except BaseException:
        recorder.abandon()
        shutil.rmtree(rd.path, ignore_errors=True)
        raise
    finish_file(rd.mcap_partial)
    return ImportResult(rd, counts, process_run(rd.path), tuple(read.damage))
