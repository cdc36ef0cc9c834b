"""The recorder's channels, and the writing of its queued items into them.

Channels (each with its schema embedded, so Foxglove opens them):

- ``/can/<bus>/rx`` and ``/can/<bus>/tx``: every received and sent frame, one channel per bus
  and direction; each block of frames handed to the recorder is one protobuf message
  (schema ``rigdaq.CanFrameBlock``, columnar, :mod:`rigdaq.record.canblock`); a message's MCAP
  ``sequence`` is the number of frames of its channel before it, so the frames are numbered
  0, 1, 2, ... with no gap, which recovery checks. (Recordings made before this encoding have
  one JSON message per frame, schema ``rigdaq.CanFrame``; the reader reads both.)
- the other channels are JSON with a JSON schema:
- ``/decoded/<name>``: decoded samples decimated to the display rate (schema
  ``rigdaq.Samples``, :mod:`rigdaq.record.decoded`).
- ``/rigdaq/events``: run events (step start/end, tare, abort, stop, recorder loss, ...;
  schema ``rigdaq.Event``); each is also written as a ``rigdaq.event`` metadata record.

:class:`ChannelWriter` is the writer thread's side of
:class:`~rigdaq.record.mcap_writer.FrameRecorder`: it registers the channels and writes one
turn's items, each channel's frames as one run of blocks.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rigdaq.canmodel.frames import Frames
from rigdaq.record import canblock, decoded
from rigdaq.record.mcap_file import McapFile

__all__ = ["DIRECTIONS", "EVENTS_TOPIC", "EVENT_SCHEMA", "ChannelWriter", "frame_topic"]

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


def frame_topic(bus: str, direction: str) -> str:
    """The channel topic of the frames of ``bus`` in ``direction`` (rx or tx)."""
    return f"/can/{bus}/{direction}"


class ChannelWriter:
    """Write the recorder's items (frames, samples, events, metadata) into its MCAP file.

    Parameters
    ----------
    file : McapFile
        The file (started by :meth:`start`).
    buses : sequence of str
        Bus names; each gets an ``rx`` and a ``tx`` frame channel.
    display_rate : float
        [Hz] rate of the ``/decoded/*`` channels.
    """

    def __init__(self, file: McapFile, buses: Sequence[str], display_rate: float) -> None:
        self.file = file
        self.buses = tuple(buses)
        self.topics: dict[str, int] = {}  # topic -> channel id
        self.frames_written: dict[str, int] = {}
        self.decoded_written = 0
        self.events_written = 0
        self._decimator = decoded.Decimator(display_rate)
        self._reported_lost: dict[str, int] = {}

    def start(self, metadata: Mapping[str, Mapping[str, str]]) -> None:
        """Start the file: schemas, the frame and event channels, the metadata (synced)."""
        f = self.file
        f.start()
        frame_schema = f.register_schema(
            canblock.SCHEMA_NAME, canblock.file_descriptor_set(), canblock.SCHEMA_ENCODING
        )
        self._samples_schema = f.register_schema("rigdaq.Samples", decoded.SAMPLES_SCHEMA)
        event_schema = f.register_schema("rigdaq.Event", EVENT_SCHEMA)
        for bus in self.buses:
            for d in DIRECTIONS:
                topic = frame_topic(bus, d)
                self.topics[topic] = f.register_channel(
                    topic, frame_schema, {"bus": bus, "direction": d}, canblock.MESSAGE_ENCODING
                )
        self.topics[EVENTS_TOPIC] = f.register_channel(EVENTS_TOPIC, event_schema)
        for name, data in metadata.items():
            f.add_metadata(name, data)
        f.sync()

    def write(self, items: list[tuple[Any, ...]], written: set[int]) -> None:
        """Write one turn's items; the frames of each channel go out as one run of blocks
        (items of other channels in between do not split them: every channel keeps its own
        order). The index of each item written is added to ``written``."""
        frames: dict[str, list[int]] = {}
        samples: list[tuple[Any, ...]] = []
        for k, item in enumerate(items):
            kind = item[0]
            if kind == "frames":
                frames.setdefault(item[1], []).append(k)
                continue
            written.add(k)
            if kind == "samples":
                samples.append(item)
                continue
            self._write_samples(samples)  # samples before an event go out before it
            samples = []
            if kind == "event":
                self.write_event(*item[1:])
            else:
                self.file.add_metadata(item[1], item[2])
        self._write_samples(samples)
        for topic, ks in frames.items():
            self._write_frames(topic, Frames.concatenate(items[k][2] for k in ks))
            written.update(ks)

    def _write_frames(self, topic: str, frames: Frames) -> None:
        cid = self.topics[topic]
        w = self.frames_written
        for block in canblock.split_blocks(frames):
            payload = np.frombuffer(canblock.encode_block(block), np.uint8)[None, :]
            first = np.array([w.get(topic, 0)], np.int64)
            t0 = np.array([block.t_ns.min()], np.int64)  # the block's t0_ns
            self.file.add_messages(cid, t0, payload, first)
            w[topic] = w.get(topic, 0) + len(block)

    def _samples_channel(self, topic: str) -> int:
        if topic not in self.topics:
            self.topics[topic] = self.file.register_channel(topic, self._samples_schema)
        return self.topics[topic]

    def _write_samples(self, items: Sequence[tuple[Any, ...]]) -> None:
        """Write queued ``samples`` items, those of one topic and columns as one batch."""
        for topic, t, cols in decoded.batches([i[1:] for i in items]):
            times, payloads = self._decimator.messages(topic, t, cols)
            if times:
                self.file.add_message_list(self._samples_channel(topic), times, payloads)
                self.decoded_written += len(times)

    def write_event(self, t: int, kind: str, message: str, data: Mapping[str, Any]) -> None:
        """An event on ``/rigdaq/events`` and as a ``rigdaq.event`` metadata record."""
        body = {"t_ns": t, "kind": kind, "message": message, "data": dict(data)}
        text = json.dumps(body)
        self.file.add_message(self.topics[EVENTS_TOPIC], t, text.encode())
        self.file.add_metadata("rigdaq.event", {"kind": kind, "json": text})
        self.events_written += 1

    def report_loss(self, lost: Mapping[str, int]) -> None:
        """A ``recorder_loss`` event per channel whose count of refused frames grew."""
        for topic, n in lost.items():
            if n > self._reported_lost.get(topic, 0):
                new = n - self._reported_lost.get(topic, 0)
                self._reported_lost[topic] = n
                self.write_event(
                    time.time_ns(),
                    "recorder_loss",
                    f"{new} frames refused (queue full)",
                    {"topic": topic, "frames": new, "total": n},
                )
