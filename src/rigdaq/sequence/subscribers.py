"""The runner's own subscribers: the recorder, the live limits and the progress display.

- :class:`RecordingSubscriber` writes every poll's :class:`~rigdaq.sequence.records.Data` into
  the run's files (frames to the MCAP, samples to the HDF5) and every document as its run
  events (:func:`~rigdaq.sequence.records.run_events`);
- :class:`LimitSubscriber` feeds the channels the live limits watch (:func:`limit_channels`)
  to a :class:`~rigdaq.sequence.limits.LimitMonitor`; the runner turns the monitor's new
  breaches into :class:`~rigdaq.sequence.records.LimitBreach` documents;
- :class:`ProgressSubscriber` hands the :class:`~rigdaq.sequence.records.Progress` documents to
  a display callable (``rigdaq run``'s progress line).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.pipeline import ConvertedBlock
from rigdaq.bus.setpoint import MODE_STOP as STOP
from rigdaq.record.live import LiveRecording
from rigdaq.sequence.limits import LimitMonitor
from rigdaq.sequence.records import Data, Document, Progress, Subscriber, Tare, run_events

__all__ = ["LimitSubscriber", "ProgressSubscriber", "RecordingSubscriber", "limit_channels"]


class RecordingSubscriber(Subscriber):
    """Writes the run into its files: each poll's frames, samples and converted rows, and each
    document as its run events (a tare also as its row of ``/tare``)."""

    def __init__(self, recording: LiveRecording) -> None:
        self.recording = recording

    def data(self, rec: Data) -> None:
        if rec.sent:
            self.recording.sent(rec.sent_bus, list(rec.sent))
        self.recording.write(rec.received, rec.samples, rec.converted)

    def document(self, doc: Document) -> None:
        if isinstance(doc, Tare):
            self.recording.tared(doc.fields())
            return
        for kind, message, data in run_events(doc):
            self.recording.event(kind, message, **data)


def _link_counts(health: Mapping[str, Any]) -> tuple[int, int]:
    """Samples lost or incomplete, and bus-off events, so far."""
    lost = int(health.get("samples_lost", 0)) + int(health.get("samples_incomplete", 0))
    offs = sum(int(b.get("bus_off_events", 0)) for b in health.get("buses", {}).values())
    return lost, offs


def limit_channels(
    rec: Data,
    c: ConvertedBlock,
    cells: tuple[str, ...],
    news: tuple[int, int],
    faulted: set[str],
    nodes: tuple[str, ...],
) -> dict[str, NDArray[Any]]:
    """The channels of one poll (``c``: its converted samples) that
    :func:`~rigdaq.sequence.limits.rig_limits` watch: each cell's tared force, displacement,
    actuator force, tracking error |commanded - displacement|, the interlock and tripped bits,
    the loss rate and bus-offs of ``news`` (samples lost and bus-offs since the last poll),
    ``canopen.NODE`` (1 once faulted)."""
    n = len(c)
    ch: dict[str, NDArray[Any]] = {name: c.force[:, i] for i, name in enumerate(cells)}
    ch["displacement"] = c.displacement
    ch["actuator_force"] = c.actuator_force
    ch["tracking_error"] = np.abs(rec.commanded - c.displacement)
    for bit in ("interlock", "tripped"):
        v = rec.samples.values.get(f"ACTUATOR_FB.{bit}")
        ch[bit] = np.zeros(n) if v is None else np.nan_to_num(v)
    lost, bus_off = news
    ch["loss_rate"] = np.full(n, lost / max(1, n))
    ch["bus_off"] = np.full(n, float(bus_off))
    for node in nodes:
        ch[f"canopen.{node}"] = np.full(n, float(node in faulted))
    return ch


class LimitSubscriber(Subscriber):
    """Feeds every poll that brought samples to a :class:`LimitMonitor` (not the ramp-down:
    the run is already stopping). ``nodes``: the CANopen nodes watched."""

    def __init__(self, monitor: LimitMonitor, cells: tuple[str, ...], nodes: tuple[str, ...] = ()):
        self.monitor, self.cells, self.nodes = monitor, cells, nodes
        self._before = (0, 0)
        self._faulted: set[str] = set()

    def data(self, rec: Data) -> None:
        if rec.mode == STOP or rec.converted is None or not len(rec):
            return
        counts = _link_counts(rec.health)
        news = (max(0, counts[0] - self._before[0]), max(0, counts[1] - self._before[1]))
        self._before = counts
        for name, node in rec.health.get("canopen", {}).items():
            if node.get("fault"):
                self._faulted.add(name)
        ch = limit_channels(rec, rec.converted, self.cells, news, self._faulted, self.nodes)
        self.monitor.update(rec.t, ch)


class ProgressSubscriber(Subscriber):
    """Hands the :class:`Progress` documents to a display callable."""

    def __init__(self, show: Callable[[Progress], None]) -> None:
        self.show = show

    def document(self, doc: Document) -> None:
        if isinstance(doc, Progress):
            self.show(doc)
