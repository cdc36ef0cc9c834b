"""MDF4 export of a run with asammdf: bus logging of the raw frames, then the processed channels.

The file holds, as CANape, asammdf and DIAdem expect (ASAM MDF 4.1 bus logging):

- ``CAN_DataFrame`` (and ``CAN_ErrorFrame`` / ``CAN_RemoteFrame`` where the run has such
  frames): structured channel groups of every recorded frame, one per bus and direction
  (received: ``Dir`` 0, sent: ``Dir`` 1; the group comment says which, e.g.
  ``CAN_DataFrame rig rx``), each in the order it was recorded, with the fields python-can's
  ``MF4Writer`` writes (``BusChannel`` = the bus's position in the rig file, from 1); the
  source is a CAN bus and the DBC is attached, so asammdf (which decodes an attached DBC on
  opening), ``MDF.extract_bus_logging`` and CANape decode it;
- ``processed``: every processed channel of the run's HDF5 file (see
  :mod:`rigdaq.interchange.channels`) with its unit and description.

Times are seconds from the header's start time, the earliest frame's or processed sample's
time (not the run's start: frames received before it would get negative times) rounded down to
the microsecond (a ``datetime`` holds no more, so readers that go through one lose nothing); no
time is negative.
Groups are appended with their first block and extended block by block, so a long run is never
held in memory whole.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from asammdf import MDF, Signal, Source
from asammdf.blocks import v4_constants as v4c
from numpy.typing import NDArray

from rigdaq.canmodel.frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    Frames,
)
from rigdaq.interchange.channels import open_columns
from rigdaq.interchange.output import new_file
from rigdaq.record.mcap_reader import McapRunReader, read_metadata
from rigdaq.record.message_runs import FrameNumbers

__all__ = ["FD_LENGTHS", "export_mdf", "frame_dtype"]

#: CAN FD data lengths by DLC code (ISO 11898-1).
FD_LENGTHS = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64])
_KINDS = ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame")


def frame_dtype(kind: str, width: int) -> np.dtype[Any]:
    """The structured record of one bus-logging frame group (python-can's MF4Writer fields)."""
    fields: list[tuple[Any, ...]] = [
        (f"{kind}.BusChannel", "<u1"),
        (f"{kind}.ID", "<u4"),
        (f"{kind}.IDE", "<u1"),
        (f"{kind}.DLC", "<u1"),
        (f"{kind}.DataLength", "<u1"),
    ]
    if kind != "CAN_RemoteFrame":
        fields.append((f"{kind}.DataBytes", "u1", (width,)))
    fields.append((f"{kind}.Dir", "<u1"))
    if kind != "CAN_RemoteFrame":
        fields += [(f"{kind}.EDL", "<u1"), (f"{kind}.BRS", "<u1"), (f"{kind}.ESI", "<u1")]
    return np.dtype(fields)


def _records(
    kind: str, frames: Frames, bus: NDArray[np.uint8], tx: NDArray[np.uint8]
) -> NDArray[Any]:
    rec = np.zeros(len(frames), frame_dtype(kind, frames.width))
    fd = (frames.flags & FLAG_FD) != 0
    rec[f"{kind}.BusChannel"] = bus
    rec[f"{kind}.ID"] = frames.id
    rec[f"{kind}.IDE"] = (frames.flags & FLAG_EXTENDED) != 0
    rec[f"{kind}.DLC"] = np.where(fd, np.searchsorted(FD_LENGTHS, frames.dlc), frames.dlc)
    rec[f"{kind}.DataLength"] = frames.dlc
    rec[f"{kind}.Dir"] = tx
    if kind != "CAN_RemoteFrame":
        rec[f"{kind}.DataBytes"] = frames.data
        rec[f"{kind}.EDL"] = fd
        rec[f"{kind}.BRS"] = (frames.flags & FLAG_BRS) != 0
        rec[f"{kind}.ESI"] = (frames.flags & FLAG_ESI) != 0
    return rec


def _kind_of(frames: Frames) -> NDArray[np.intp]:
    """0 data, 1 error, 2 remote (the index into ``_KINDS``) per frame."""
    kind = np.zeros(len(frames), np.intp)
    kind[(frames.flags & FLAG_REMOTE) != 0] = 2
    kind[(frames.flags & FLAG_ERROR) != 0] = 1
    return kind


class _Groups:
    """Channel groups appended on their first block, extended afterwards."""

    def __init__(self, mdf: MDF) -> None:
        self.mdf = mdf
        self.index: dict[str, int] = {}

    def add(self, name: str, t: NDArray[np.float64], signals: list[Signal]) -> None:
        if name in self.index:
            arrays = [(t, None)] + [(s.samples, None) for s in signals]
            self.mdf.extend(self.index[name], arrays)
            return
        self.index[name] = len(self.mdf.groups)
        self.mdf.append(signals, acq_name=name, comment=name)


def _rig_buses(meta: Mapping[str, Mapping[str, str]]) -> tuple[dict[str, int], set[str]]:
    """Each bus's number (its position in the rig file, from 1) and the CAN FD buses."""
    rig = yaml.safe_load(meta["rig"]["yaml"]) if "rig" in meta else {}
    buses = rig.get("can", {}).get("buses", {})
    fd = {name for name, b in buses.items() if b.get("fd")}
    return {name: i + 1 for i, name in enumerate(buses)}, fd


class _FrameGroups:
    """One channel group per frame kind, bus and direction, filled in file order."""

    def __init__(
        self, groups: _Groups, t0: int, attachment: Any, fd: set[str], block: int = 1 << 16
    ) -> None:
        self.groups, self.t0, self.attachment, self.block = groups, t0, attachment, block
        self.fd = fd  # buses whose groups hold 64 data bytes a frame from the first block on
        self.pending: dict[tuple[str, str, int, bool], list[Frames]] = {}
        self.count: dict[tuple[str, str, int, bool], int] = {}

    def add(self, bus: str, number: int, tx: bool, frames: Frames) -> None:
        kinds = _kind_of(frames)
        for k, kind in enumerate(_KINDS):
            sel = np.flatnonzero(kinds == k)
            if sel.size == 0:
                continue
            key = (kind, bus, number, tx)
            self.pending.setdefault(key, []).append(frames.take(sel))
            self.count[key] = self.count.get(key, 0) + int(sel.size)
            if self.count[key] >= self.block:
                self._write(key)

    def _write(self, key: tuple[str, str, int, bool]) -> None:
        kind, bus, number, tx = key
        frames = Frames.concatenate(self.pending.pop(key))
        self.count[key] = 0
        if bus in self.fd and frames.width < 64:
            frames = Frames.concatenate([frames, Frames.empty(64)])
        t = (frames.t_ns - self.t0) / 1e9
        n = len(frames)
        rec = _records(kind, frames, np.full(n, number, np.uint8), np.full(n, tx, np.uint8))
        source = Source(
            name=bus, path=f"CAN{number}", comment=f"rigdaq bus {bus}",
            source_type=v4c.SOURCE_BUS, bus_type=v4c.BUS_TYPE_CAN,
        )  # fmt: skip
        sig = Signal(rec, t, name=kind, source=source, attachment=self.attachment)
        self.groups.add(f"{kind} {bus} {'tx' if tx else 'rx'}", t, [sig])

    def close(self) -> None:
        for key in list(self.pending):
            self._write(key)


def _write_frames(
    groups: _Groups, reader: McapRunReader, meta: Mapping[str, Mapping[str, str]], t0: int
) -> int:
    buses, fd = _rig_buses(meta)
    out = _FrameGroups(groups, t0, _attachment(meta), fd)
    n = 0
    for run in reader.frame_runs():
        number = buses.setdefault(run.bus, len(buses) + 1)
        out.add(run.bus, number, run.direction == "tx", run.frames)
        n += len(run.frames)
    out.close()
    return n


def _write_processed(groups: _Groups, h5: Path, t0: int) -> int:
    f, cols = open_columns(h5)
    try:
        offset = (cols.start_ns - t0) / 1e9
        for block in cols.blocks():
            t = block["time"] + offset
            signals = [
                Signal(block[c.name], t, name=c.name, unit=c.unit, comment=c.description)
                for c in cols.columns
            ]
            groups.add("processed", t, signals)
        return cols.rows
    finally:
        f.close()


def _attachment(meta: Mapping[str, Mapping[str, str]]) -> Any:
    """The first bus's DBC as an embedded attachment (data, file name, md5)."""
    for key, rec in meta.items():
        if key.startswith("dbc/"):
            data = rec["text"].encode()
            return data, f"{key[4:]}.dbc", hashlib.md5(data).digest()
    return None


def export_mdf(mcap: Path, h5: Path, target: Path) -> tuple[Path, int, int]:
    """Write ``target`` (MDF 4.10) from a run's MCAP and HDF5; returns it, frames and rows.

    Raises
    ------
    RecordingError
        ``target`` exists, or the run cannot be read.
    """
    meta = read_metadata(mcap)
    reader = McapRunReader(mcap)
    firsts = [t for t in (_first_frame_ns(McapRunReader(mcap)), _first_sample_ns(h5)) if t]
    # a run without frames or samples: its recorded start
    start = min(firsts) if firsts else int(meta.get("run", {}).get("start_ns", "0") or 0)
    t0 = start - start % 1000
    mdf = MDF(version="4.10")
    mdf.header.abs_time = t0
    mdf.header.comment = (
        f"rigdaq run {meta.get('run', {}).get('id', mcap.parent.name)}; "
        "times [s] from the first frame"
    )
    groups = _Groups(mdf)
    try:
        frames = _write_frames(groups, reader, meta, t0)
        rows = _write_processed(groups, h5, t0)
        with new_file(target) as partial, partial.open("xb") as out:
            mdf.save(out, compression=2)  # a file object: asammdf renames no path
    finally:
        mdf.close()
    return target, frames, rows


def _first_sample_ns(h5: Path) -> int | None:
    """The time [ns] of the run's first processed sample: on the fitted sample clock, it can
    precede the first frame's arrival (by 40 ns in a test). None: the file holds no sample."""
    f, cols = open_columns(h5)
    try:
        for block in cols.blocks():
            if len(block["time"]):
                return cols.start_ns + int(np.floor(float(block["time"][0]) * 1e9))
        return None
    finally:
        f.close()


def _first_frame_ns(reader: McapRunReader) -> int | None:
    """The time [ns] of the run's earliest frame (a frame received before the run's start
    included), from the messages' log times (a block's is its earliest frame's): no frame is
    decoded. None: the run holds no frame."""
    runs = reader.can_runs(decode=())
    first = [int(r.log_time.min()) for r in runs if isinstance(r, FrameNumbers) and len(r.log_time)]
    return min(first) if first else None
