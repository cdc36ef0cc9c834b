"""The frame recorder: a bounded queue and a writer thread in front of an MCAP file.

:class:`FrameRecorder` never blocks its callers (the receive path and the setpoint stream):
``put_*`` appends to a queue bounded in frames and returns at once; a full queue refuses the
block and counts the frames as lost (``stats().frames_lost``, an event in the file, and the
``recorder`` metadata record at the end). The writer thread closes a chunk, writes it and
fsyncs the file whenever the chunk holds ``chunk_size`` uncompressed bytes, or when the oldest
item not yet written (queued, or in the open chunk) is ``flush_interval`` seconds old: one age,
in wall-clock time, for the queue and the chunk together, counted from the frame's own time
where that is a receive time on this machine's clock (a live acquisition's: the time the
acquisition's poll took is then counted too), else from the hand-over. So a kill -9 or a power
loss costs at most the frames received in the last ``flush_interval``, plus the time the writer
takes to write one chunk, at any rate it sustains. (It takes the queue in batches: when the
oldest item is due, or when ``WAKE_FRAMES`` frames or an event are queued, so it holds the GIL
in few, longer turns.) A write error (a full disk)
stops the writer; ``check()`` then raises :class:`~rigdaq.errors.RecordingError` in the caller,
and everything written before stays readable.

The channels and how each is written: :mod:`rigdaq.record.channels`.
"""

from __future__ import annotations

import collections
import errno
import json
import os
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import can
import numpy as np
from numpy.typing import ArrayLike

from rigdaq.canmodel.frames import Frames
from rigdaq.errors import RecordingError
from rigdaq.record.channels import ChannelWriter, frame_topic
from rigdaq.record.mcap_file import McapFile

__all__ = ["FrameRecorder", "RecorderStats"]

#: Queued frames that wake the writer at once; fewer wait for it (until the oldest was handed
#: over ``flush_interval`` ago), so it writes in batches and holds the GIL in few, longer turns.
WAKE_FRAMES = 4096
#: [s] frames whose times lie this far back on the wall clock at most are taken as received
#: live, and age from their own time (see :func:`_received_age`).
LOG_TIME_WINDOW = 10.0
FrameInput = Frames | Sequence[can.Message]


def now_ns() -> int:
    """Wall-clock time [ns since Unix epoch]."""
    return time.time_ns()


@dataclass
class RecorderStats:
    """Counts of a recorder; ``frames_written``/``frames_lost`` per channel topic."""

    frames_written: dict[str, int] = field(default_factory=dict)
    frames_synced: dict[str, int] = field(default_factory=dict)  # durable: fsynced chunks
    frames_lost: dict[str, int] = field(default_factory=dict)
    decoded_written: int = 0
    events_written: int = 0
    chunks: int = 0
    bytes_written: int = 0
    queue_high_water: int = 0
    error: str | None = None

    @property
    def total_lost(self) -> int:
        """Frames refused by a full queue or not written after an error."""
        return sum(self.frames_lost.values())

    def as_dict(self) -> dict[str, Any]:
        """JSON-able copy."""
        return {
            "frames_written": dict(self.frames_written),
            "frames_synced": dict(self.frames_synced),
            "frames_lost": dict(self.frames_lost),
            "decoded_written": self.decoded_written,
            "events_written": self.events_written,
            "chunks": self.chunks,
            "bytes_written": self.bytes_written,
            "queue_high_water": self.queue_high_water,
            "error": self.error,
        }


def _as_frames(frames: FrameInput) -> Frames:
    if isinstance(frames, Frames):
        return frames
    return Frames.from_messages(list(frames), width=None)


def _received_age(frames: Frames) -> float:
    """[s] since the oldest of ``frames`` was received, where their times are on this machine's
    wall clock (within the last ``LOG_TIME_WINDOW``: a live acquisition's receive times); 0
    for other times (an imported log, an adapter's own clock): they age from the hand-over."""
    age = (now_ns() - int(frames.t_ns.min())) / 1e9
    return age if 0.0 < age <= LOG_TIME_WINDOW else 0.0


def _open_exclusive(path: Path) -> Any:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    return os.fdopen(fd, "wb", buffering=0)


class FrameRecorder:
    """Record CAN frames, decoded samples and events to an MCAP file from any thread.

    Parameters
    ----------
    path : path
        File to create; it must not exist (created with O_EXCL, never overwritten).
    buses : sequence of str
        Bus names; each gets an ``rx`` and a ``tx`` frame channel.
    metadata : mapping, optional
        Metadata records (name -> {key: text}) written at the start (rig, calibrations, ...).
    chunk_size : int
        Uncompressed bytes per chunk at most.
    flush_interval : float
        [s] the oldest a frame gets (queued or in the open chunk, from its receive time where
        it has one on this machine's clock, else from its hand-over) before its chunk is
        closed, written and fsynced.
    queue_frames : int
        Frames the queue holds before refusing (loss is counted, never hidden).
    compression : str
        ``zstd`` (default), ``lz4`` or ``none``.
    fsync : bool
        fsync at every chunk (power-loss bound); off only for benchmarks of the page cache.
    display_rate : float
        [Hz] rate of the ``/decoded/*`` channels.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        buses: Sequence[str] = ("rig",),
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        chunk_size: int = 1 << 20,
        flush_interval: float = 0.5,
        queue_frames: int = 1 << 20,
        compression: str = "zstd",
        fsync: bool = True,
        display_rate: float = 50.0,
    ) -> None:
        if flush_interval <= 0 or display_rate <= 0 or queue_frames < 1:
            raise ValueError("flush_interval, display_rate and queue_frames must be positive")
        self.path = Path(path)
        self.buses = tuple(buses)
        self.flush_interval = flush_interval
        self.queue_frames = queue_frames
        self.display_rate = display_rate
        try:
            self._stream = _open_exclusive(self.path)
        except FileExistsError:
            raise RecordingError(f"{self.path} exists: recordings are never overwritten") from None
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc.strerror}") from exc
        self._file = McapFile(
            self._stream, chunk_size=chunk_size, compression=compression, fsync=fsync
        )
        self._stats = RecorderStats()
        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._queued = 0
        self._cond = threading.Condition()
        self._stop = False
        self._error: RecordingError | None = None
        self._out = ChannelWriter(self._file, self.buses, display_rate)
        self._chunk_since: float | None = None  # hand-over of the open chunk's oldest item
        self._written: set[int] = set()
        self._queued_since: float | None = None  # hand-over of the oldest queued item
        self._wake_at = 0.0  # when the writer's current wait ends
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="rigdaq-recorder", daemon=True)
        try:
            self._out.start(metadata or {})
        except OSError as exc:
            self._stream.close()
            raise self._fail(exc) from exc
        self._thread.start()

    # --- producer side (any thread, never blocks)
    def _offer(
        self, item: tuple[Any, ...], frames: int, topic: str | None, age: float = 0.0
    ) -> bool:
        """Queue ``item`` (``frames`` of ``topic``), ``age`` [s] old already; False if refused."""
        with self._cond:
            if self._error is not None or self._stop or self._queued + frames > self.queue_frames:
                if topic is not None:
                    lost = self._stats.frames_lost
                    lost[topic] = lost.get(topic, 0) + frames
                return False
            since = time.monotonic() - age
            if self._queued_since is None or since < self._queued_since:
                self._queued_since = since
            self._queue.append(item)
            self._queued += frames
            self._stats.queue_high_water = max(self._stats.queue_high_water, self._queued)
            due_earlier = since + self.flush_interval < self._wake_at  # than the writer sleeps
            if due_earlier or item[0] in ("event", "metadata") or self._queued >= WAKE_FRAMES:
                self._cond.notify()
            return True

    def put_frames(self, bus: str, frames: FrameInput, direction: str = "rx") -> bool:
        """Queue frames of ``bus`` (received: ``rx``, sent: ``tx``); False if refused (lost).

        ``frames`` is a :class:`Frames`, or python-can messages.
        """
        topic = frame_topic(bus, direction)
        if topic not in self._out.topics:
            raise RecordingError(f"no channel {topic}: buses are {self.buses}, directions rx/tx")
        fr = _as_frames(frames)
        if len(fr) == 0:
            return True
        return self._offer(("frames", topic, fr), len(fr), topic, _received_age(fr))

    def put_sent(self, bus: str, messages: FrameInput) -> bool:
        """Queue frames sent on ``bus`` (the setpoint stream)."""
        return self.put_frames(bus, messages, "tx")

    def put_samples(
        self, t_ns: ArrayLike, values: Mapping[str, ArrayLike], name: str = "samples"
    ) -> bool:
        """Queue decoded samples for ``/decoded/<name>``, decimated there to the display rate.

        ``t_ns`` [ns since epoch] and every column have one value per sample.
        """
        t = np.asarray(t_ns, np.int64)
        cols = {k: np.asarray(v, np.float64) for k, v in values.items()}
        return self._offer(("samples", f"/decoded/{name}", t, cols), 0, None)

    def put_event(self, kind: str, message: str = "", t_ns: int | None = None, **data: Any) -> bool:
        """Queue a run event (JSON-able ``data``); also written as a metadata record.

        Events ``process`` reads: ``step_start`` (index, name, type), ``step_end`` (index,
        status, reason), ``tare`` (sample_start, sample_stop, applies_from: the sample numbers
        of the tare window [start, stop) and of the first sample tared with it), ``abort``
        (reason).
        """
        t = now_ns() if t_ns is None else int(t_ns)
        json.dumps(data)
        return self._offer(("event", t, kind, message, data), 0, None)

    def put_metadata(self, name: str, data: Mapping[str, str]) -> bool:
        """Queue a metadata record (written at once, outside chunks)."""
        return self._offer(("metadata", name, dict(data)), 0, None)

    def wait_room(self, frames: int) -> None:
        """Block until ``frames`` more fit in the queue (for offline writers such as an import,
        which must not outrun the writer; the live paths never call it).

        Raises
        ------
        RecordingError
            The writer has stopped on an error.
        """
        with self._cond:
            while (
                self._error is None and self._queued and self._queued + frames > self.queue_frames
            ):
                self._cond.wait(0.1)
        self.check()

    def check(self) -> None:
        """Raise the writer's :class:`RecordingError` if it has stopped on an error."""
        if self._error is not None:
            raise self._error

    @property
    def failed(self) -> bool:
        """True once the writer stopped on an error."""
        return self._error is not None

    def stats(self) -> RecorderStats:
        """A copy of the counts."""
        with self._cond:
            s, out = self._stats, self._out
            return RecorderStats(
                frames_written=dict(out.frames_written),
                frames_synced=dict(s.frames_synced),
                frames_lost=dict(s.frames_lost),
                decoded_written=out.decoded_written,
                events_written=out.events_written,
                chunks=self._file.stats.chunk_count,
                bytes_written=self._file.offset,
                queue_high_water=s.queue_high_water,
                error=s.error,
            )

    # --- writer thread
    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._stop and not self._urgent() and (wait := self._wait_time()) > 0:
                    self._wake_at = time.monotonic() + wait
                    self._cond.wait(wait)
                items = list(self._queue)
                since, self._queued_since = self._queued_since, None
                self._queue.clear()
                stop = self._stop
            self._written = set()
            if self._error is None:
                try:
                    self._out.write(items, self._written)
                    with self._cond:
                        lost = dict(self._stats.frames_lost)
                    self._out.report_loss(lost)
                    if not self._file.chunk_pending:
                        self._chunk_since = None
                    elif self._chunk_since is None:  # opened (or re-opened by size) by these
                        self._chunk_since = time.monotonic() if since is None else since
                    self._maybe_flush(stop)
                except (OSError, RecordingError) as exc:
                    self._fail(exc)
            with self._cond:
                for k, item in enumerate(items):
                    if item[0] == "frames":
                        self._queued -= len(item[2])
                        if self._error is not None and k not in self._written:
                            lost = self._stats.frames_lost
                            lost[item[1]] = lost.get(item[1], 0) + len(item[2])
                self._cond.notify_all()
            if stop:
                return

    def _urgent(self) -> bool:
        """Work the writer must do now: an event or metadata, or WAKE_FRAMES frames queued."""
        return self._queued >= WAKE_FRAMES or any(
            i[0] in ("event", "metadata") for i in self._queue
        )

    def _wait_time(self) -> float:
        """[s] until the oldest item not yet written (queued or in the open chunk) was handed
        over ``flush_interval`` ago (<= 0: due now); ``flush_interval`` when there is none."""
        since = [t for t in (self._queued_since, self._chunk_since) if t is not None]
        if not since:
            return self.flush_interval
        return min(since) + self.flush_interval - time.monotonic()

    def _maybe_flush(self, stop: bool) -> None:
        """Close, write and fsync the open chunk if its oldest item is due (or at the end)."""
        due = self._chunk_since is not None and (
            time.monotonic() - self._chunk_since >= self.flush_interval
        )
        if due or stop:
            self._file.flush()
            self._chunk_since = None
            self._stats.frames_synced = dict(self._out.frames_written)

    def _fail(self, exc: BaseException) -> RecordingError:
        if isinstance(exc, RecordingError):
            err = exc
        elif isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
            err = RecordingError(
                f"disk full writing {self.path}: recording stopped; everything written before "
                "is intact (run `rigdaq recover` on the run)"
            )
        else:
            err = RecordingError(f"cannot write {self.path}: {exc}")
        with self._cond:
            self._error = err
            self._stats.error = str(err)
        return err

    # --- end
    def close(self, metadata: Mapping[str, Mapping[str, str]] | None = None) -> RecorderStats:
        """Drain the queue, write final metadata and the summary; close the file.

        Raises
        ------
        RecordingError
            The writer had stopped on an error (the file is closed, unfinished, readable by
            recovery).
        """
        if self._closed:
            self.check()
            return self.stats()
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join()
        self._closed = True
        try:
            if self._error is None:
                rec = {"stats": json.dumps(self.stats().as_dict())}
                for name, data in {**(metadata or {}), "rigdaq.recorder": rec}.items():
                    self._file.add_metadata(name, data)
                self._file.finish()
        except OSError as exc:
            self._fail(exc)
        finally:
            self._stream.close()
        self.check()
        return self.stats()

    def abandon(self) -> None:
        """Stop the writer and close the file without finishing it (as a crash would leave it
        after the last flush); for tests and for giving up after an error."""
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join()
        self._closed = True
        self._stream.close()

    def __enter__(self) -> FrameRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        elif not self._closed:
            self.abandon()
