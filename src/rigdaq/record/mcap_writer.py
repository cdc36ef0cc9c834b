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

Channels (each with its schema embedded, so Foxglove opens them):

- ``/can/<bus>/rx`` and ``/can/<bus>/tx``: every received and sent frame, one channel per bus
  and direction; each block of frames handed to the recorder is one protobuf message
  (schema ``rigdaq.CanFrameBlock``, columnar, :mod:`rigdaq.record.canblock`); a message's MCAP
  ``sequence`` is the number of frames of its channel before it, so the frames are numbered
  0, 1, 2, ... with no gap, which recovery checks. (Recordings made before this encoding have
  one JSON message per frame, schema ``rigdaq.CanFrame``; the reader reads both.)
- the other channels are JSON with a JSON schema:
- ``/decoded/<name>``: decoded samples decimated to ``display_rate`` (schema
  ``rigdaq.Samples``).
- ``/rigdaq/events``: run events (step start/end, tare, abort, recorder loss; schema
  ``rigdaq.Event``); each is also written as a ``rigdaq.event`` metadata record.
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
from rigdaq.record import canblock, decoded
from rigdaq.record.mcap_file import McapFile

__all__ = [
    "EVENTS_TOPIC",
    "EVENT_SCHEMA",
    "FrameRecorder",
    "RecorderStats",
    "frame_topic",
]

EVENTS_TOPIC = "/rigdaq/events"
EVENT_SCHEMA: dict[str, Any] = {
    "title": "rigdaq.Event",
    "type": "object",
    "properties": {
        "t_ns": {"type": "integer", "description": "event time [ns since Unix epoch]"},
        "kind": {"type": "string", "description": "step_start, step_end, tare, abort, ..."},
        "message": {"type": "string"},
        "data": {"type": "object", "description": "kind-specific fields"},
    },
    "required": ["t_ns", "kind", "message", "data"],
}
DIRECTIONS = ("rx", "tx")
#: Queued frames that wake the writer at once; fewer wait for it (until the oldest was handed
#: over ``flush_interval`` ago), so it writes in batches and holds the GIL in few, longer turns.
WAKE_FRAMES = 4096
#: [s] frames whose times lie this far back on the wall clock at most are taken as received
#: live, and age from their own time (see :func:`_received_age`).
LOG_TIME_WINDOW = 10.0
FrameInput = Frames | Sequence[can.Message]


def frame_topic(bus: str, direction: str) -> str:
    """The channel topic of the frames of ``bus`` in ``direction`` (rx or tx)."""
    return f"/can/{bus}/{direction}"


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
        self._channels: dict[str, int] = {}
        self._decimator = decoded.Decimator(display_rate)
        self._reported_lost: dict[str, int] = {}
        self._chunk_since: float | None = None  # hand-over of the open chunk's oldest item
        self._written: set[int] = set()
        self._queued_since: float | None = None  # hand-over of the oldest queued item
        self._wake_at = 0.0  # when the writer's current wait ends
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="rigdaq-recorder", daemon=True)
        try:
            self._begin(metadata or {})
        except OSError as exc:
            self._stream.close()
            raise self._fail(exc) from exc
        self._thread.start()

    # --- set-up (caller thread, before the writer starts)
    def _begin(self, metadata: Mapping[str, Mapping[str, str]]) -> None:
        f = self._file
        f.start()
        self._frame_schema = f.register_schema(
            canblock.SCHEMA_NAME, canblock.file_descriptor_set(), canblock.SCHEMA_ENCODING
        )
        self._samples_schema = f.register_schema("rigdaq.Samples", decoded.SAMPLES_SCHEMA)
        event_schema = f.register_schema("rigdaq.Event", EVENT_SCHEMA)
        for bus in self.buses:
            for d in DIRECTIONS:
                topic = frame_topic(bus, d)
                self._channels[topic] = f.register_channel(
                    topic,
                    self._frame_schema,
                    {"bus": bus, "direction": d},
                    canblock.MESSAGE_ENCODING,
                )
        self._channels[EVENTS_TOPIC] = f.register_channel(EVENTS_TOPIC, event_schema)
        for name, data in metadata.items():
            f.add_metadata(name, data)
        f.sync()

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
        if topic not in self._channels:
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
            s = self._stats
            return RecorderStats(
                frames_written=dict(s.frames_written),
                frames_synced=dict(s.frames_synced),
                frames_lost=dict(s.frames_lost),
                decoded_written=s.decoded_written,
                events_written=s.events_written,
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
                    self._write_items(items)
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

    def _write_items(self, items: list[tuple[Any, ...]]) -> None:
        """Write a batch; the frames of each channel go out as one run of blocks (items of
        other channels in between do not split them: every channel keeps its own order)."""
        frames: dict[str, list[int]] = {}
        samples: list[tuple[Any, ...]] = []
        for k, item in enumerate(items):
            kind = item[0]
            if kind == "frames":
                frames.setdefault(item[1], []).append(k)
                continue
            self._written.add(k)
            if kind == "samples":
                samples.append(item)
                continue
            self._write_sample_items(samples)  # samples before an event go out before it
            samples = []
            if kind == "event":
                self._write_event(*item[1:])
            else:
                self._file.add_metadata(item[1], item[2])
        self._write_sample_items(samples)
        for topic, ks in frames.items():
            self._write_frames(topic, Frames.concatenate(items[k][2] for k in ks))
            self._written.update(ks)
        self._report_loss()

    def _maybe_flush(self, stop: bool) -> None:
        """Close, write and fsync the open chunk if its oldest item is due (or at the end)."""
        due = self._chunk_since is not None and (
            time.monotonic() - self._chunk_since >= self.flush_interval
        )
        if due or stop:
            self._file.flush()
            self._chunk_since = None
            self._stats.frames_synced = dict(self._stats.frames_written)

    def _write_frames(self, topic: str, frames: Frames) -> None:
        cid = self._channels[topic]
        w = self._stats.frames_written
        for block in canblock.split_blocks(frames):
            payload = np.frombuffer(canblock.encode_block(block), np.uint8)[None, :]
            first = np.array([w.get(topic, 0)], np.int64)
            t0 = np.array([block.t_ns.min()], np.int64)  # the block's t0_ns
            self._file.add_messages(cid, t0, payload, first)
            w[topic] = w.get(topic, 0) + len(block)

    def _samples_channel(self, topic: str) -> int:
        if topic not in self._channels:
            self._channels[topic] = self._file.register_channel(topic, self._samples_schema)
        return self._channels[topic]

    def _write_sample_items(self, items: Sequence[tuple[Any, ...]]) -> None:
        """Write queued ``samples`` items, those of one topic and columns as one batch."""
        for topic, t, cols in decoded.batches([i[1:] for i in items]):
            times, payloads = self._decimator.messages(topic, t, cols)
            if times:
                self._file.add_message_list(self._samples_channel(topic), times, payloads)
                self._stats.decoded_written += len(times)

    def _write_event(self, t: int, kind: str, message: str, data: Mapping[str, Any]) -> None:
        body = {"t_ns": t, "kind": kind, "message": message, "data": dict(data)}
        text = json.dumps(body)
        self._file.add_message(self._channels[EVENTS_TOPIC], t, text.encode())
        self._file.add_metadata("rigdaq.event", {"kind": kind, "json": text})
        self._stats.events_written += 1

    def _report_loss(self) -> None:
        with self._cond:
            lost = dict(self._stats.frames_lost)
        for topic, n in lost.items():
            if n > self._reported_lost.get(topic, 0):
                new = n - self._reported_lost.get(topic, 0)
                self._reported_lost[topic] = n
                self._write_event(
                    now_ns(),
                    "recorder_loss",
                    f"{new} frames refused (queue full)",
                    {"topic": topic, "frames": new, "total": n},
                )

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
