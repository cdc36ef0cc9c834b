"""Recovery of an unfinished MCAP (kill -9, power loss, full disk) into a valid file.

The writer closes and fsyncs a chunk once its oldest frame is ``flush_interval`` old; what a
crash leaves is a file whose complete records end somewhere before a half-written or missing
chunk, with no summary or footer. :func:`recover_mcap` reads every complete record with
:class:`~rigdaq.record.mcap_reader.McapRunReader`, writes them unchanged (same payload bytes,
times and sequence numbers) into a new, finished MCAP, checks that each frame channel's
sequence numbers run without a gap, and reports what was lost.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Metadata

from rigdaq.errors import RecordingError
from rigdaq.record.losses import Gap, Losses
from rigdaq.record.mcap_file import McapFile
from rigdaq.record.mcap_format import MAGIC
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.mcap_records import Damage
from rigdaq.record.message_runs import MessageRun
from rigdaq.record.run import fsync_dir

__all__ = ["RecoveryReport", "recover_mcap", "recover_run"]


@dataclass
class RecoveryReport:
    """What recovery kept and lost.

    ``frames`` and ``messages`` per topic; ``losses`` the frame channels' sequence gaps (with
    their time spans) and the damaged regions skipped; ``first_ns``/``last_ns`` the time span
    kept; ``trailing_bytes`` what followed the last complete record (the torn write, if any);
    ``last_frame_ns`` the time of the last frame kept per frame channel (a block message's log
    time is its first frame's); ``file_mtime_ns`` the last time the crashed file was written,
    so ``unflushed_s`` = mtime - last frame kept is the span the writer had received but not
    yet written when it last wrote. It is what a crash at that write lost; a process killed
    later lost that and the time since (the kill's time is not in the file: a caller who knows
    it measures the loss as kill time - ``last_frame_ns``).
    """

    source: str
    target: str
    was_finished: bool
    frames: dict[str, int] = field(default_factory=dict)
    messages: int = 0
    metadata: int = 0
    losses: Losses = field(default_factory=Losses)
    first_ns: int | None = None
    last_ns: int | None = None
    trailing_bytes: int = 0
    file_mtime_ns: int = 0
    last_frame_ns: dict[str, int] = field(default_factory=dict)

    @property
    def contiguous(self) -> bool:
        """True when no frame channel has a sequence gap."""
        return not self.losses.gaps

    @property
    def corrupt(self) -> str | None:
        """The damaged regions skipped, in one line (None if none)."""
        return "; ".join(d.describe() for d in self.losses.damage) or None

    @property
    def unflushed_s(self) -> float:
        """[s] between the last frame kept and the file's last write (see the class)."""
        if not self.last_frame_ns:
            return 0.0
        return max(0.0, (self.file_mtime_ns - max(self.last_frame_ns.values())) / 1e9)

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
        ]
        if self.losses:
            lines.append(
                f"  DATA LOST: {self.losses.frames_lost} frames over "
                f"{self.losses.seconds_lost:.3f} s; every intact chunk was kept"
            )
            lines += self.losses.lines()
        else:
            lines.append("  sequence counters contiguous, no damaged chunk")
        return "\n".join(lines)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RecoveryReport:
        """The report :meth:`as_dict` wrote (``recovery.json``)."""
        names = ("source", "target", "was_finished", "frames", "messages", "metadata")
        report = cls(**{k: d[k] for k in names})
        report.first_ns, report.last_ns = d["first_ns"], d["last_ns"]
        report.trailing_bytes, report.file_mtime_ns = d["trailing_bytes"], d["file_mtime_ns"]
        report.last_frame_ns = dict(d.get("last_frame_ns", {}))
        report.losses = Losses(
            gaps=[Gap(**g) for g in d["gaps"]], damage=[Damage(**x) for x in d["damage"]]
        )
        return report

    def as_dict(self) -> dict[str, Any]:
        """JSON-able copy."""
        d = {k: v for k, v in vars(self).items() if k != "losses"}
        d.update(self.losses.as_dict())
        d["contiguous"] = self.contiguous
        d["unflushed_s"] = self.unflushed_s
        return d


def _copy(reader: McapRunReader, out: McapFile, report: RecoveryReport) -> None:
    """Copy every readable record into ``out``. A channel is registered at its first message,
    from the reader's best copy of it (a chunk's CRC-checked one over a damaged top-level
    record), and those without messages at the end."""
    ids: dict[int, int] = {}
    schema_ids: dict[int, int] = {0: 0}
    last: dict[str, MessageRun] = {}  # the last run of each frame channel

    def register(channel: Channel) -> None:
        schema = reader.schemas.get(channel.schema_id)
        if schema is not None and schema.id not in schema_ids:
            schema_ids[schema.id] = out.register_schema(
                schema.name, bytes(schema.data), schema.encoding
            )
        ids[channel.id] = out.register_channel(
            channel.topic,
            schema_ids.get(channel.schema_id, 0),
            channel.metadata,
            channel.message_encoding,
        )

    for rec in reader.records():
        if isinstance(rec, Metadata):
            out.add_metadata(rec.name, rec.metadata)
            report.metadata += 1
        elif isinstance(rec, MessageRun):
            if rec.channel.id not in ids:
                register(rec.channel)
            _copy_run(rec, ids, out, report)
            if rec.channel.topic.startswith("/can/"):
                last[rec.channel.topic] = rec
    for cid, channel in sorted(reader.channels.items()):
        if cid not in ids:
            register(channel)
    report.last_frame_ns = {t: run.last_frame_ns() for t, run in sorted(last.items())}


def _copy_run(run: MessageRun, ids: dict[int, int], out: McapFile, report: RecoveryReport) -> None:
    topic = run.channel.topic
    out.add_messages(ids[run.channel.id], run.log_time, run.payload, run.sequence)
    report.messages += len(run)
    if not topic.startswith("/can/"):
        return
    seq, t_ns = run.frame_numbers()  # a message holds one frame (JSON) or a block of them
    report.frames[topic] = report.frames.get(topic, 0) + len(seq)
    report.losses.add(topic, seq, t_ns)
    lo, hi = int(run.log_time.min()), int(run.log_time.max())
    report.first_ns = lo if report.first_ns is None else min(report.first_ns, lo)
    report.last_ns = hi if report.last_ns is None else max(report.last_ns, hi)


def _create(path: Path) -> int:
    try:
        return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise RecordingError(f"{path} exists: recovery never overwrites a file") from None
    except OSError as exc:
        raise RecordingError(f"cannot create {path}: {exc.strerror}") from None


def recover_mcap(source: str | Path, target: str | Path) -> RecoveryReport:
    """Rewrite the complete, undamaged records of ``source`` into a new, valid MCAP ``target``.

    ``target`` must not exist (it is created exclusively; on a failure it is removed again);
    ``source`` is left untouched. A ``rigdaq.recovery`` metadata record in the target holds
    the report.

    Raises
    ------
    RecordingError
        ``source`` is not an MCAP file, or ``target`` exists or cannot be written.
    """
    src, dst = Path(source), Path(target)
    reader = McapRunReader(src)
    report = RecoveryReport(str(src), str(dst), was_finished=False)
    report.file_mtime_ns = src.stat().st_mtime_ns
    fd = _create(dst)
    try:
        with os.fdopen(fd, "wb", buffering=0) as f:
            out = McapFile(f)
            out.start()
            _copy(reader, out, report)
            report.was_finished = reader.finished
            report.trailing_bytes = (
                0 if reader.finished else src.stat().st_size - reader.valid_bytes
            )
            report.losses.damage = list(reader.damage)
            out.add_metadata("rigdaq.recovery", {"report": json.dumps(report.as_dict())})
            out.finish()
    except OSError as exc:
        dst.unlink(missing_ok=True)
        raise RecordingError(f"cannot write {dst}: {exc.strerror or exc}") from exc
    except BaseException:
        dst.unlink(missing_ok=True)
        raise
    return report


def recover_run(run: str | Path) -> tuple[RecoveryReport, Path | None]:
    """Recover a crashed run: a valid ``run.mcap`` from ``run.mcap.partial``, then its HDF5.

    Everything is built under temporary names (``*.recovering``) and renamed only when all of
    it is complete, ``run.mcap`` last: a failed attempt (a full disk, a kill) leaves the run as
    it was and can simply be retried. The partial MCAP is kept untouched; the report goes to
    ``recovery.json``; a crashed live ``run.h5.partial`` (unopenable after kill -9, derived
    data only) is renamed to ``run.h5.crashed`` and ``run.h5`` is re-derived from the
    recovered MCAP.

    Returns
    -------
    (RecoveryReport, Path or None)
        The report and the HDF5 written (None if the MCAP holds no frames to process).

    Raises
    ------
    RecordingError
        The run is finished already, or recovery cannot write.
    """
    from rigdaq.record.process import process_mcap
    from rigdaq.record.run import REPORT_NAME, open_run

    rd = open_run(run)
    journal = rd.path / JOURNAL
    if _finish_commit(rd.path, journal):  # an earlier recovery was killed while renaming
        report = RecoveryReport.from_dict(json.loads((rd.path / REPORT_NAME).read_text()))
        return report, rd.hdf5 if rd.hdf5.exists() else None
    if rd.mcap.exists():
        raise RecordingError(_not_to_recover(rd.mcap))
    tmp_mcap = rd.path / (rd.mcap.name + RECOVERING)
    tmp_h5 = rd.path / (rd.hdf5.name + RECOVERING)
    tmp_report = rd.path / (REPORT_NAME + RECOVERING)
    for stale in (tmp_mcap, tmp_h5, tmp_report):  # an earlier attempt's, never finished
        stale.unlink(missing_ok=True)
    try:
        report = recover_mcap(rd.mcap_partial, tmp_mcap)
        h5 = None
        if sum(report.frames.values()):
            process_mcap(tmp_mcap, rd.path, tmp_h5, source_name=rd.mcap.name)
            h5 = rd.hdf5
        _write_new(tmp_report, json.dumps(report.as_dict(), indent=2))
        moves = [(tmp_h5, rd.hdf5)] if h5 is not None else []
        if rd.hdf5_partial.exists():
            moves.append((rd.hdf5_partial, rd.path / "run.h5.crashed"))
        moves += [(tmp_report, rd.path / REPORT_NAME), (tmp_mcap, rd.mcap)]  # run.mcap: last
        _commit(moves, journal)
    except OSError as exc:
        _undo(tmp_mcap, tmp_h5, tmp_report)
        raise RecordingError(f"cannot recover {rd.path}: {exc.strerror or exc}") from exc
    except BaseException:
        _undo(tmp_mcap, tmp_h5, tmp_report)
        raise
    report.target = str(rd.mcap)
    return report, h5


def _not_to_recover(mcap: Path) -> str:
    """Why ``run.mcap`` is not recovered, saying what the file is: a finished MCAP, an MCAP
    that does not end as one (a copy of an unfinished file) or no MCAP at all."""
    with open(mcap, "rb") as f:
        head = f.read(len(MAGIC))
        size = f.seek(0, os.SEEK_END)
        f.seek(max(0, size - len(MAGIC)))
        tail = f.read(len(MAGIC))
    if head != MAGIC:
        return (
            f"{mcap} is not an MCAP file (its first bytes are not the MCAP magic, "
            f"{size} bytes): nothing to recover"
        )
    if size < 2 * len(MAGIC) or tail != MAGIC:
        return (
            f"{mcap} is an MCAP that does not end with the MCAP magic (unfinished, named as a "
            f"finished one): rename it {mcap.name}.partial to recover it"
        )
    return f"{mcap.parent} has a finished {mcap.name}: nothing to recover"


RECOVERING = ".recovering"
"""Suffix of the files a recovery builds before they are renamed into place together."""
JOURNAL = "recovery.commit"
"""The renames of a recovery being committed (exists only while it renames)."""


def _commit(moves: list[tuple[Path, Path]], journal: Path) -> None:
    """Rename each (src, dst), never replacing a dst: all of them or, on an error, none.

    The renames are listed in ``journal`` first, so a recovery killed half-way through them
    is completed by the next ``recover`` (:func:`_finish_commit`).
    """
    _write_new(journal, json.dumps([[s.name, d.name] for s, d in moves]))
    fsync_dir(journal.parent)
    done: list[tuple[Path, Path]] = []
    try:
        for src, dst in moves:
            os.link(src, dst)
            os.unlink(src)
            done.append((src, dst))
    except OSError:
        for src, dst in reversed(done):
            os.link(dst, src)
            os.unlink(dst)
        journal.unlink()
        raise
    fsync_dir(journal.parent)
    journal.unlink()


def _finish_commit(run_dir: Path, journal: Path) -> bool:
    """Complete the renames a killed recovery listed; False if there is nothing to complete
    (no journal, or a torn one: then no rename had started)."""
    if not journal.exists():
        return False
    try:
        moves = [(run_dir / Path(s).name, run_dir / Path(d).name) for s, d in json.loads(
            journal.read_text()
        )]  # fmt: skip
    except (ValueError, TypeError):
        journal.unlink()
        return False
    for src, dst in moves:
        if src.exists() and dst.exists():  # linked, not yet unlinked
            src.unlink()
        elif src.exists():
            os.link(src, dst)
            os.unlink(src)
    fsync_dir(run_dir)
    journal.unlink()
    return True


def _write_new(path: Path, text: str) -> None:
    with open(path, "x", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _undo(*paths: Path) -> None:
    for p in paths:
        p.unlink(missing_ok=True)
