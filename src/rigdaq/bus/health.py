"""Link-health record of an acquisition: losses, bad frames, error frames, bus-off, reopen count.

Every count that says a frame or sample did not arrive intact lives here, always readable as a
JSON-able :meth:`LinkHealth.snapshot` (stored with each run). Writers: the receive thread of each
bus (frames, error frames, buffer-full losses, bus-off, kernel drops) and the consumer (decoding
and alignment). Each counter has one writer; a lock guards only the dictionaries' key sets so
that a snapshot taken from any thread is consistent.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "CAN_ERR_BUSOFF",
    "CAN_ERR_CRTL",
    "CAN_ERR_RESTARTED",
    "CONTROLLER_STATUS",
    "ERROR_CLASSES",
    "BusHealth",
    "LinkHealth",
    "NodeHealth",
    "decode_error_frame",
]

#: SocketCAN error classes, carried in the id of an error frame (linux/can/error.h).
ERROR_CLASSES: Mapping[int, str] = {
    0x001: "tx_timeout",
    0x002: "lost_arbitration",
    0x004: "controller",
    0x008: "protocol",
    0x010: "transceiver",
    0x020: "no_ack",
    0x040: "bus_off",
    0x080: "bus_error",
    0x100: "restarted",
    0x200: "counters",
}
#: Controller status bits in data[1] of a CAN_ERR_CRTL error frame.
CONTROLLER_STATUS: Mapping[int, str] = {
    0x01: "rx_overflow",
    0x02: "tx_overflow",
    0x04: "rx_warning",
    0x08: "tx_warning",
    0x10: "rx_passive",
    0x20: "tx_passive",
    0x40: "active",
}
CAN_ERR_CRTL = 0x004
CAN_ERR_BUSOFF = 0x040
CAN_ERR_RESTARTED = 0x100


def decode_error_frame(class_bits: int, data: bytes | bytearray) -> tuple[list[str], list[str]]:
    """Error classes and controller-status names of one SocketCAN error frame.

    Examples
    --------
    >>> decode_error_frame(0x44, bytes([0, 0x01, 0, 0, 0, 0, 0, 0]))
    (['controller', 'bus_off'], ['rx_overflow'])
    """
    classes = [n for bit, n in ERROR_CLASSES.items() if class_bits & bit]
    status: list[str] = []
    if class_bits & CAN_ERR_CRTL and len(data) > 1:
        status = [n for bit, n in CONTROLLER_STATUS.items() if data[1] & bit]
    return classes, status


def _ident(frame_id: int, extended: bool) -> str:
    return f"0x{frame_id:08X}" if extended else f"0x{frame_id:03X}"


def _bump(d: dict[Any, int], key: Any, n: int = 1) -> None:
    d[key] = d.get(key, 0) + n


@dataclass
class BusHealth:
    """Counts of one bus, written by its receive thread.

    ``buffer_full`` counts frames thrown away because rigdaq's ring buffer was full (a stalled
    consumer), ``ring_dropped`` the same per (id, extended); ``kernel_drops`` the socket's
    receive-queue drops where the interface exposes them (SocketCAN), else None with the
    reason in ``kernel_drops_note``.
    """

    name: str
    frames: int = 0
    error_frames: int = 0
    error_classes: dict[str, int] = field(default_factory=dict)
    controller_status: dict[str, int] = field(default_factory=dict)
    buffer_full: int = 0
    ring_dropped: dict[tuple[int, bool], int] = field(default_factory=dict)
    bus_off_events: int = 0
    reopen_count: int = 0
    receive_errors: int = 0
    kernel_drops: int | None = None
    kernel_drops_note: str = ""
    rcvbuf_bytes: int | None = None
    stopped: str | None = None
    last_error: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """A JSON-able copy."""
        return {
            "frames": self.frames,
            "error_frames": self.error_frames,
            "error_classes": dict(self.error_classes),
            "controller_status": dict(self.controller_status),
            "buffer_full": self.buffer_full,
            "ring_dropped": {_ident(*k): v for k, v in self.ring_dropped.items()},
            "bus_off_events": self.bus_off_events,
            "reopen_count": self.reopen_count,
            "receive_errors": self.receive_errors,
            "kernel_drops": self.kernel_drops,
            "kernel_drops_note": self.kernel_drops_note,
            "rcvbuf_bytes": self.rcvbuf_bytes,
            "stopped": self.stopped,
            "last_error": self.last_error,
        }


@dataclass
class NodeHealth:
    """One CANopen node's link, written by its bus's CANopen master (:mod:`rigdaq.bus.canopen`).

    ``state`` is the NMT state its last heartbeat gave, ``heartbeats`` how many arrived,
    ``heartbeat_lost`` how often none came for the node's heartbeat timeout, ``emcy`` every EMCY
    it sent (code, error register, text), ``tpdos`` its TPDO mapping as read by SDO at start,
    ``scaling`` the check of its inputs' CiA 404 unit and digits against the EDS at start
    (``checked: mV/V, 6 digits``, ``not reported by the node``, ``not in the EDS``);
    ``fault`` the first of: an EMCY reporting an error, its heartbeat lost, its leaving
    OPERATIONAL while the run goes on (latched: a faulted node stops the run, named).
    """

    name: str
    bus: str
    node_id: int
    state: str = ""
    heartbeats: int = 0
    heartbeat_lost: int = 0
    emcy: list[dict[str, Any]] = field(default_factory=list)
    tpdos: list[str] = field(default_factory=list)
    scaling: str = ""
    fault: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """A JSON-able copy."""
        return {
            "bus": self.bus,
            "node_id": self.node_id,
            "state": self.state,
            "heartbeats": self.heartbeats,
            "heartbeat_lost": self.heartbeat_lost,
            "emcy": [dict(e) for e in self.emcy],
            "tpdos": list(self.tpdos),
            "scaling": self.scaling,
            "fault": self.fault,
        }


class LinkHealth:
    """Link-health record of one acquisition (all buses).

    Attributes
    ----------
    buses : dict[str, BusHealth]
        Per-bus receive counts.
    messages : dict[str, int]
        Valid frames decoded per message.
    missing_frames : dict[str, int]
        Frames of each aligned message absent from emitted samples (counter gaps).
    late_frames, duplicate_frames : dict[str, int]
        Frames arriving after their sample was emitted; repeats of a (counter, message).
    unknown_ids : dict[int, int]
        Data frames with an id the DBC does not know.
    rejected_frames : dict[str, int]
        Frames of a known id never decoded, per ``KEY: reason`` (over-long for the bus, a
        message rigdaq cannot decode, a multiplexer value of no signal set); kept raw.
    clock_drift_ppm : dict[str, float]
        Each time-framed device's clock period against the nominal one, estimated from its
        frames' timestamps [ppm].
    wrong_dlc : dict[str, int]
        Frames of a known id with a length other than the DBC's (dropped, never decoded).
    flags : dict[str, int]
        Frames with an overload or fault bit set, per ``MESSAGE.signal``.
    samples_complete, samples_incomplete, samples_lost : int
        Emitted samples with all frames, emitted NaN-filled samples, samples of which no frame
        arrived at all.
    nodes : dict[str, NodeHealth]
        The CANopen nodes of the buses (heartbeat, EMCY, NMT state, fault), by node name.
    """

    def __init__(self, bus_names: tuple[str, ...] = ()) -> None:
        self._lock = threading.RLock()
        self.buses: dict[str, BusHealth] = {n: BusHealth(n) for n in bus_names}
        self.messages: dict[str, int] = {}
        self.missing_frames: dict[str, int] = {}
        self.late_frames: dict[str, int] = {}
        self.duplicate_frames: dict[str, int] = {}
        self.unknown_ids: dict[int, int] = {}
        self.rejected_frames: dict[str, int] = {}
        self.clock_drift_ppm: dict[str, float] = {}
        self.sources: dict[str, tuple[str, int, bool]] = {}
        self.wrong_dlc: dict[str, int] = {}
        self.flags: dict[str, int] = {}
        self.samples_complete = 0
        self.samples_incomplete = 0
        self.samples_lost = 0
        self.nodes: dict[str, NodeHealth] = {}

    def bus(self, name: str) -> BusHealth:
        """The record of bus ``name``, created on first use."""
        with self._lock:
            return self.buses.setdefault(name, BusHealth(name))

    def count(self, table: str, key: Any, n: int = 1) -> None:
        """Add ``n`` to ``table[key]`` (``table`` one of the dictionary attributes)."""
        if n:
            with self._lock:
                _bump(getattr(self, table), key, n)

    def add_source(self, key: str, bus: str, frame_id: int, extended: bool) -> None:
        """Declare aligned message ``key``'s bus and id, so a ring drop of its frames and the
        counter gap it leaves are counted as one lost frame (:attr:`lost_by_cause`)."""
        with self._lock:
            self.sources[key] = (bus, frame_id, extended)

    def set_drift(self, key: str, ppm: float) -> None:
        """The latest clock-drift estimate of time-framed message ``key`` [ppm]."""
        with self._lock:
            self.clock_drift_ppm[key] = ppm

    def count_ring_drop(self, bus: str, frame_id: int, extended: bool, n: int = 1) -> None:
        """``n`` frames of ``bus`` (one id) thrown away because its ring was full."""
        b = self.bus(bus)
        with self._lock:
            b.buffer_full += n
            _bump(b.ring_dropped, (frame_id, extended), n)

    def count_error_frame(self, bus: str, class_bits: int, data: bytes | bytearray) -> bool:
        """Record one error frame on ``bus``; True if it reports bus-off."""
        classes, status = decode_error_frame(class_bits, data)
        b = self.bus(bus)
        with self._lock:
            b.error_frames += 1
            for c in classes:
                _bump(b.error_classes, c)
            for s in status:
                _bump(b.controller_status, s)
        busoff = bool(class_bits & CAN_ERR_BUSOFF)
        if busoff:
            b.bus_off_events += 1
        return busoff

    def node(self, name: str, bus: str = "", node_id: int = 0) -> NodeHealth:
        """The record of CANopen node ``name``, created on first use."""
        with self._lock:
            return self.nodes.setdefault(name, NodeHealth(name, bus, node_id))

    def node_fault(self, name: str, why: str) -> None:
        """CANopen node ``name`` faulted (the first reason is kept)."""
        with self._lock:
            h = self.node(name)
            if h.fault is None:
                h.fault = why

    @property
    def node_faults(self) -> dict[str, str]:
        """CANopen nodes that faulted, with the first reason."""
        with self._lock:
            return {n: h.fault for n, h in self.nodes.items() if h.fault}

    @property
    def lost_by_cause(self) -> dict[str, int]:
        """Frames known lost, each counted once, by cause.

        ``ring_full``: thrown away by rigdaq's ring (every one, whether or not a counter gap
        shows it); ``kernel_drop``: the socket's drops; ``counter_gap``: frames of aligned
        messages missing from emitted samples beyond what those two explain (lost on the
        wire, in the device or the driver). A ring drop of a message's frame leaves a counter
        gap of that message once later frames arrive; that gap is not counted again, nor is a
        gap up to the kernel's drop count (which names no message).
        """
        with self._lock:
            ring = kernel = 0
            for b in self.buses.values():
                ring += b.buffer_full
                kernel += b.kernel_drops or 0
            missing: dict[tuple[str, int, bool], int] = {}
            for key, n in self.missing_frames.items():
                src = self.sources.get(key)
                ident = src if src is not None else (key, -1, False)
                missing[ident] = missing.get(ident, 0) + n
            gap = 0
            for (bus, fid, ext), n in missing.items():
                rx = self.buses.get(bus)
                dropped = rx.ring_dropped.get((fid, ext), 0) if rx is not None else 0
                gap += max(0, n - dropped)
            return {
                "counter_gap": gap - min(gap, kernel),
                "ring_full": ring,
                "kernel_drop": kernel,
            }

    @property
    def frames_lost(self) -> int:
        """All frames known lost, each once: the sum of :attr:`lost_by_cause`."""
        return sum(self.lost_by_cause.values())

    @property
    def stopped(self) -> dict[str, str]:
        """Buses whose receive thread stopped, with the reason."""
        with self._lock:
            return {n: b.stopped for n, b in self.buses.items() if b.stopped}

    def snapshot(self) -> dict[str, Any]:
        """A JSON-able copy of every count (ids as ``0x...`` strings); ``canopen`` where the
        buses have CANopen nodes."""
        with self._lock:
            nodes = {"canopen": {n: h.as_dict() for n, h in self.nodes.items()}}
            return {
                "buses": {n: b.as_dict() for n, b in self.buses.items()},
                "messages": dict(self.messages),
                "missing_frames": dict(self.missing_frames),
                "late_frames": dict(self.late_frames),
                "duplicate_frames": dict(self.duplicate_frames),
                "unknown_ids": {f"0x{k:X}": v for k, v in self.unknown_ids.items()},
                "rejected_frames": dict(self.rejected_frames),
                "clock_drift_ppm": dict(self.clock_drift_ppm),
                "wrong_dlc": dict(self.wrong_dlc),
                "flags": dict(self.flags),
                "samples_complete": self.samples_complete,
                "samples_incomplete": self.samples_incomplete,
                "samples_lost": self.samples_lost,
                "frames_lost": self.frames_lost,
                "lost_by_cause": self.lost_by_cause,
                **(nodes if self.nodes else {}),
            }
