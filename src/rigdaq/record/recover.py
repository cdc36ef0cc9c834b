"""Recovery of an unfinished MCAP (kill -9, power loss, full disk) into a valid file.

The writer closes and fsyncs a chunk at least every ``flush_interval``; what a crash leaves is a
file whose complete records end somewhere before a half-written or missing chunk, with no
summary or footer. :func:`recover_mcap` reads every complete record with
:class:`~rigdaq.record.mcap_reader.McapRunReader`, writes them unchanged (same payload bytes,
times and sequence numbers) into a new, finished MCAP, checks that each frame channel's
sequence numbers run without a gap, and reports what was lost.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Channel, Metadata, Schema

from rigdaq.errors import RecordingError
from rigdaq.record.mcap_file import McapFile
from rigdaq.record.mcap_reader import McapRunReader, MessageRun

__all__ = ["RecoveryReport", "recover_mcap", "recover_run"]


@dataclass
class RecoveryReport:
    """What recovery kept and lost.

    ``frames`` and ``messages`` per topic; ``gaps`` lists (topic, after sequence, missing
    count) where a frame channel's sequence jumps; ``first_ns``/``last_ns`` the time span kept;
    ``trailing_bytes`` what followed the last complete record (the torn write, if any);
    ``file_mtime_ns`` the last time the crashed file was written, so ``unflushed_s`` =
    mtime - last frame bounds the span lost after the last flush.
    """

    source: str
    target: str
    was_finished: bool
    frames: dict[str, int] = field(default_factory=dict)
    messages: int = 0
    metadata: int = 0
    gaps: list[tuple[str, int, int]] = field(default_factory=list)
    first_ns: int | None = None
    last_ns: int | None = None
    trailing_bytes: int = 0
    file_mtime_ns: int = 0
    corrupt: str | None = None

    @property
    def contiguous(self) -> bool:
        """True when no frame channel has a sequence gap."""
        return not self.gaps

    @property
    def unflushed_s(self) -> float:
        """[s] between the last frame kept and the file's last write (the loss bound seen)."""
        if self.last_ns is None:
            return 0.0
        return max(0.0, (self.file_mtime_ns - self.last_ns) / 1e9)

    def summary(self) -> str:
        """A few lines for the terminal."""
        total = sum(self.frames.values())
        span = 0.0 if self.first_ns is None else (self.last_ns or 0) / 1e9 - self.first_ns / 1e9
        lines = [
            f"recovered {total} frames ({span:.3f} s) from {self.source} into {self.target}",
            *(f"  {t}: {n} frames" for t, n in sorted(self.frames.items())),
            f"  torn tail: {self.trailing_bytes} bytes discarded; file last written "
            f"{self.unflushed_s:.3f} s after the last frame kept (frames received after the "
            "last flush are lost)",
            "  sequence counters contiguous"
            if self.contiguous
            else f"  sequence gaps: {self.gaps}",
        ]
        if self.corrupt:
            lines.append(f"  stopped at a corrupt chunk: {self.corrupt}")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """JSON-able copy."""
        d = asdict(self)
        d["contiguous"] = self.contiguous
        d["unflushed_s"] = self.unflushed_s
        return d


def _copy(reader: McapRunReader, out: McapFile, report: RecoveryReport) -> None:
    ids: dict[int, int] = {}
    schema_ids: dict[int, int] = {0: 0}
    next_seq: dict[str, int] = {}
    for rec in reader.records():
        if isinstance(rec, Schema) and rec.id not in schema_ids:
            schema_ids[rec.id] = out.register_schema(rec.name, bytes(rec.data), rec.encoding)
        elif isinstance(rec, Channel) and rec.id not in ids:
            ids[rec.id] = out.register_channel(
                rec.topic, schema_ids.get(rec.schema_id, 0), rec.metadata, rec.message_encoding
            )
        elif isinstance(rec, Metadata):
            out.add_metadata(rec.name, rec.metadata)
            report.metadata += 1
        elif isinstance(rec, MessageRun):
            _copy_run(rec, ids, out, report, next_seq)


def _copy_run(
    run: MessageRun,
    ids: dict[int, int],
    out: McapFile,
    report: RecoveryReport,
    next_seq: dict[str, int],
) -> None:
    topic = run.channel.topic
    out.add_messages(ids[run.channel.id], run.log_time, run.payload, run.sequence)
    report.messages += len(run)
    if not topic.startswith("/can/"):
        return
    counts = run.frame_counts()  # a message holds one frame (JSON) or a block of them
    report.frames[topic] = report.frames.get(topic, 0) + int(counts.sum())
    ends = run.sequence + counts  # the sequence each message's successor must have
    expected = np.concatenate([[next_seq.get(topic, 0)], ends[:-1]])
    for j in np.flatnonzero(run.sequence != expected).tolist():
        report.gaps.append((topic, int(expected[j] - 1), int(run.sequence[j] - expected[j])))
    next_seq[topic] = int(ends[-1])
    lo, hi = int(run.log_time.min()), int(run.log_time.max())
    report.first_ns = lo if report.first_ns is None else min(report.first_ns, lo)
    report.last_ns = hi if report.last_ns is None else max(report.last_ns, hi)


def recover_mcap(source: str | Path, target: str | Path) -> RecoveryReport:
    """Rewrite the complete records of ``source`` into a new, valid MCAP ``target``.

    ``target`` must not exist (it is created exclusively); ``source`` is left untouched.
    A ``rigdaq.recovery`` metadata record in the target holds the report.

    Raises
    ------
    RecordingError
        ``source`` is not an MCAP file, or ``target`` exists or cannot be written.
    """
    src, dst = Path(source), Path(target)
    reader = McapRunReader(src)
    report = RecoveryReport(str(src), str(dst), was_finished=False)
    report.file_mtime_ns = src.stat().st_mtime_ns
    try:
        fd = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise RecordingError(f"{dst} exists: recovery never overwrites a file") from None
    try:
        with os.fdopen(fd, "wb", buffering=0) as f:
            out = McapFile(f)
            out.start()
            _copy(reader, out, report)
            report.was_finished = reader.finished
            report.trailing_bytes = src.stat().st_size - reader.valid_bytes
            report.corrupt = reader.corrupt
            if reader.finished:
                report.trailing_bytes = 0
            out.add_metadata("rigdaq.recovery", {"report": json.dumps(report.as_dict())})
            out.finish()
    except OSError as exc:
        raise RecordingError(f"cannot write {dst}: {exc}") from exc
    return report


def recover_run(run: str | Path) -> tuple[RecoveryReport, Path | None]:
    """Recover a crashed run: a valid ``run.mcap`` from ``run.mcap.partial``, then its HDF5.

    The partial MCAP is kept untouched; the report is written to ``recovery.json``; a crashed
    live ``run.h5.partial`` (unopenable after kill -9, derived data only) is renamed to
    ``run.h5.crashed`` and ``run.h5`` is re-derived from the recovered MCAP.

    Returns
    -------
    (RecoveryReport, Path or None)
        The report and the HDF5 written (None if the MCAP holds no frames to process).

    Raises
    ------
    RecordingError
        The run is finished already, or recovery cannot write.
    """
    from rigdaq.record.process import process_run
    from rigdaq.record.run import REPORT_NAME, open_run

    rd = open_run(run)
    if rd.mcap.exists():
        raise RecordingError(f"{rd.path} has a finished {rd.mcap.name}: nothing to recover")
    report = recover_mcap(rd.mcap_partial, rd.mcap)
    (rd.path / REPORT_NAME).write_text(json.dumps(report.as_dict(), indent=2))
    if rd.hdf5_partial.exists():
        os.replace(rd.hdf5_partial, rd.path / "run.h5.crashed")
    h5 = None
    if sum(report.frames.values()):
        h5 = process_run(rd.path).path
    return report, h5
