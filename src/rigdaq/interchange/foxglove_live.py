"""Live channels over the Foxglove WebSocket protocol (``foxglove-sdk``): the monitor and the run.

:class:`FoxgloveLive` starts a Foxglove WebSocket server (its own SDK context, so two servers in
one process never share channels) and publishes, as JSON with a JSON schema each:

- ``/rigdaq/channels``: displacement [m], actuator and spring force [N] and every cell's tared
  force [N] (``cells.<L>``), decimated to ``rate`` (the latest sample of each period);
- ``/rigdaq/loads/<6clc>``: the six-component loads Fx, Fy, Fz [N], Mx, My, Mz [N.m];
- ``/rigdaq/limits``: the live limit state (none, indicate, hold, stop) and its reason, with the
  step and the run's time (``rigdaq run``, through :class:`FoxgloveRun`);
- ``/rigdaq/link``: link health (frames and samples lost, complete and incomplete samples,
  error frames, bus-off events);
- ``/rigdaq/events``: run events as the recording holds them (steps, tare, limit breaches).

In ``rigdaq run`` the server is one more subscriber of the runner (:class:`FoxgloveRun`): each
poll's converted samples and link health, each document as its run events, each progress
document as the limit state. ``rigdaq monitor`` publishes to :class:`FoxgloveLive` directly.

Open Foxglove, connect to ``ws://HOST:PORT`` and load ``rigs/foxglove/rigdaq-layout.json`` for
the rig's panels (force-displacement plot, cell forces, loads, link health). Publishing never
blocks the caller: the SDK queues per client and drops the oldest data for a slow one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import foxglove

from rigdaq.canmodel.frames import nanoseconds
from rigdaq.errors import ConfigError
from rigdaq.sequence.records import Data, Document, Progress, Subscriber, run_events

if TYPE_CHECKING:
    from rigdaq.bus.pipeline import ConvertedBlock

__all__ = ["DEFAULT_PORT", "LOAD_NAMES", "FoxgloveLive", "FoxgloveRun"]

DEFAULT_PORT = 8765
LOAD_NAMES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
_NUMBER = {"type": ["number", "null"]}


def _schema(title: str, properties: Mapping[str, Any]) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": dict(properties)}


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


class FoxgloveLive:
    """A Foxglove WebSocket server publishing a rig's live data (see the module docstring).

    Parameters
    ----------
    cells, loadcells : sequence of str
        The rig's cell and 6clc names (the channels' schemas list them).
    port : int
        TCP port (0: any free one; :attr:`port` says which).
    host : str
        Address to bind (``127.0.0.1``: this machine only; ``0.0.0.0`` to let others in).
    rate : float
        [Hz] samples published per second at most.

    Raises
    ------
    ConfigError
        The server cannot listen on ``host:port``.
    """

    def __init__(
        self,
        cells: list[str] | tuple[str, ...],
        loadcells: list[str] | tuple[str, ...],
        *,
        port: int = DEFAULT_PORT,
        host: str = "127.0.0.1",
        rate: float = 50.0,
    ) -> None:
        self.cells, self.loadcells, self.rate = tuple(cells), tuple(loadcells), rate
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name="rigdaq", host=host, port=port, context=self.context
            )
        except RuntimeError as exc:
            raise ConfigError("command line", "--foxglove", port, f"a free port ({exc})") from None
        self.host = host
        ch = {
            "displacement": _NUMBER, "actuator_force": _NUMBER, "loadcell_spring_force": _NUMBER,
            "cells": _schema("rigdaq.CellForces", {c: _NUMBER for c in self.cells}),
        }  # fmt: skip
        self._channels = self._channel("/rigdaq/channels", _schema("rigdaq.LiveChannels", ch))
        loads = _schema("rigdaq.Loads", {k: _NUMBER for k in LOAD_NAMES})
        self._loads = {lc: self._channel(f"/rigdaq/loads/{lc}", loads) for lc in self.loadcells}
        self._limits = self._channel(
            "/rigdaq/limits",
            _schema(
                "rigdaq.LimitState",
                {"action": {"type": "string"}, "reason": {"type": "string"},
                 "step": {"type": "string"}, "run_time": _NUMBER},
            ),
        )  # fmt: skip
        counts = ("frames_lost", "samples_lost", "samples_complete", "samples_incomplete",
                  "error_frames", "bus_off_events")  # fmt: skip
        self._link = self._channel(
            "/rigdaq/link", _schema("rigdaq.LinkHealth", {k: {"type": "integer"} for k in counts})
        )
        self._events = self._channel(
            "/rigdaq/events",
            _schema("rigdaq.Event", {"t_ns": {"type": "integer"}, "kind": {"type": "string"},
                                     "message": {"type": "string"}, "data": {"type": "object"}}),
        )  # fmt: skip
        self._period_ns = max(1, round(1e9 / rate))
        self._next_tick = -1

    def _channel(self, topic: str, schema: dict[str, Any]) -> foxglove.Channel:
        return foxglove.Channel(topic, schema=schema, message_encoding="json", context=self.context)

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self.server.port)

    @property
    def url(self) -> str:
        """``ws://host:port`` for Foxglove's "Open connection"."""
        return f"ws://{self.host}:{self.port}"

    def publish(self, block: ConvertedBlock, t_ns: Any) -> int:
        """Publish the samples of ``block`` (``t_ns``: their times [ns since the epoch]) at the
        rate; returns how many were published."""
        published = 0
        for i, t in enumerate(int(x) for x in t_ns):
            tick = t // self._period_ns
            if tick < self._next_tick:
                continue
            self._next_tick = tick + 1
            self._sample(block, i, t)
            published += 1
        return published

    def _sample(self, c: ConvertedBlock, i: int, t: int) -> None:
        msg: dict[str, Any] = {
            "displacement": _finite(float(c.displacement[i])),
            "actuator_force": _finite(float(c.actuator_force[i])),
            "cells": {cell: _finite(float(c.force[i, k])) for k, cell in enumerate(c.cells)},
        }
        if len(self.loadcells) >= 2:
            msg["loadcell_spring_force"] = _finite(float(c.loadcell_spring_force[i]))
        self._channels.log(msg, log_time=t)
        for lc, ch in self._loads.items():
            v = c.loads[lc][i]
            ch.log({k: _finite(float(x)) for k, x in zip(LOAD_NAMES, v, strict=True)}, log_time=t)

    def limits(self, action: str, reason: str, step: str = "", run_time: float = 0.0) -> None:
        """The live limit state (``action``: none, indicate, hold or stop)."""
        self._limits.log(
            {"action": action, "reason": reason, "step": step, "run_time": run_time},
            log_time=time.time_ns(),
        )

    def link(self, health: Mapping[str, Any]) -> None:
        """Link health (a ``LinkHealth.snapshot()``): its counts, and the error frames and
        bus-off events summed over the buses."""
        msg: dict[str, Any] = {k: v for k, v in health.items() if isinstance(v, int | float)}
        buses = health.get("buses", {}).values()
        msg["error_frames"] = sum(int(b.get("error_frames", 0)) for b in buses)
        msg["bus_off_events"] = sum(int(b.get("bus_off_events", 0)) for b in buses)
        self._link.log(msg, log_time=time.time_ns())

    def event(self, event: Mapping[str, Any]) -> None:
        """A run event ({t_ns, kind, message, data}, as the recording keeps it)."""
        self._events.log(dict(event), log_time=int(event.get("t_ns", time.time_ns())))

    def close(self) -> None:
        """Stop the server (clients see it go)."""
        self.server.stop()


class FoxgloveRun(Subscriber):
    """A run on Foxglove: a subscriber of the runner publishing to ``live`` each poll's
    converted samples (at their arrival times) and link health, each progress document as
    the limit state, and every other document as the run events the recording writes."""

    def __init__(self, live: FoxgloveLive) -> None:
        self.live = live

    def data(self, rec: Data) -> None:
        if rec.converted is not None and len(rec):
            self.live.publish(rec.converted, nanoseconds(rec.samples.arrival))
        self.live.link(rec.health)

    def document(self, doc: Document) -> None:
        if isinstance(doc, Progress):
            action = doc.action.name.lower()
            self.live.limits(action, doc.reason, doc.step.label, doc.run_time)
            return
        t = time.time_ns()
        for kind, message, data in run_events(doc):
            self.live.event({"t_ns": t, "kind": kind, "message": message, "data": data})
