"""Frozen dataclasses for the CAN section of a rig file: buses, channel map, setpoint stream."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.pdo import CanopenNode
from rigdaq.loadcell.units import CellInput

#: The sample-counter signal of a device message whose bus names no other (``counters``).
DEFAULT_COUNTER = "counter"


@dataclass(frozen=True)
class BusConfig:
    """One CAN bus as python-can opens it.

    ``interface`` and ``channel`` go to ``can.Bus`` unchanged (any interface python-can supports);
    ``bitrate`` is used for bus-load estimates and passed where the interface takes it;
    ``dbc`` is the absolute path of the DBC file describing the frames on this bus;
    ``counters`` names the sample-counter signal of device messages, as (message, signal)
    pairs, where it is not ``counter`` (rig file ``framing: {MESSAGE: {counter: SIGNAL}}``),
    ``syncs`` the messages released by a SYNC frame, as (message, SYNC message) pairs
    (``framing: {MESSAGE: {sync: SYNC}}``), ``timed`` the counter-less messages placed on the
    sample clock by timestamp (``framing: {MESSAGE: time}``); ``produce_sync`` the SYNC message
    rigdaq sends at the sample rate (``produce_sync: SYNC``; empty: another node sends it);
    ``canopen`` the CANopen nodes on the bus (``canopen: {nodes: ...}``; their TPDOs are
    messages of ``decoder``, see :mod:`rigdaq.config.canopen`);
    ``decoder`` is the DBC loaded and compiled once by the rig loader (see :meth:`codec`).
    """

    name: str
    interface: str
    channel: str
    bitrate: int
    fd: bool
    dbc: Path
    counters: tuple[tuple[str, str], ...] = ()
    decoder: BlockDecoder | None = field(default=None, compare=False, repr=False)
    syncs: tuple[tuple[str, str], ...] = ()
    timed: tuple[str, ...] = ()
    produce_sync: str = ""
    canopen: tuple[CanopenNode, ...] = ()

    def codec(self) -> BlockDecoder:
        """The bus's compiled DBC: the one the rig loader carried, else compiled once per file."""
        return self.decoder if self.decoder is not None else BlockDecoder.cached(self.dbc)

    def counter_signal(self, message_key: str) -> str:
        """The sample-counter signal of the message with key ``message_key``."""
        dec = self.codec()
        for ref, signal in self.counters:
            if dec.resolve(ref, signal).key == message_key:
                return signal
        return DEFAULT_COUNTER

    def framing(self, message_key: str) -> tuple[str, str]:
        """How message ``message_key``'s frames find their sample: ``("counter", SIGNAL)``,
        ``("sync", SYNC_KEY)`` (the frames after each SYNC frame) or ``("time", "")`` (by
        timestamp on the sample clock)."""
        dec = self.codec()
        for ref, sync in self.syncs:
            if dec.resolve(ref).key == message_key:
                return "sync", dec.resolve(sync).key
        if any(dec.resolve(ref).key == message_key for ref in self.timed):
            return "time", ""
        return "counter", self.counter_signal(message_key)


_RATIO = CellInput()  # a bridge ratio in V/V, the default


@dataclass(frozen=True)
class ChannelSource:
    """Where one named channel (a cell such as ``L4``, or ``displacement``) comes from.

    ``input`` says, for a cell, what the signal measures and its conversion to SI (from the
    DBC signal's unit, or the rig file's two-point ``scale`` of amplifier digits).
    """

    name: str
    bus: str
    message: str
    signal: str
    input: CellInput = _RATIO


@dataclass(frozen=True)
class SetpointConfig:
    """The actuator setpoint stream: bus, DBC message and rate [Hz]."""

    bus: str
    message: str
    rate: float


@dataclass(frozen=True)
class CanConfig:
    """The whole CAN section of a rig file.

    ``sample_rate`` [Hz] is the amplifiers' common sample clock; every device frame carries the
    sample counter of that clock (a signal of any name and width, per message: see
    :meth:`BusConfig.counter_signal`), so channels are aligned by counter, never by arrival.
    """

    buses: tuple[BusConfig, ...]
    channels: tuple[ChannelSource, ...]
    setpoint: SetpointConfig
    sample_rate: float

    def bus(self, name: str) -> BusConfig:
        """The bus called ``name`` (KeyError if absent; the loader guarantees references exist)."""
        for b in self.buses:
            if b.name == name:
                return b
        raise KeyError(name)

    def channel(self, name: str) -> ChannelSource:
        """The source of channel ``name``."""
        for c in self.channels:
            if c.name == name:
                return c
        raise KeyError(name)


def on_channel(
    config: CanConfig, interface: str | None = None, channel: str | None = None
) -> CanConfig:
    """The CAN section with every bus moved to ``interface`` / ``channel`` (where one is not
    given, the setpoint bus's): tests, vcan0, parallel runs, a private virtual channel. The one
    helper for "move every bus", for the hardware path and the simulator alike."""
    if interface is None and channel is None:
        return config
    first = config.bus(config.setpoint.bus)
    iface, chan = interface or first.interface, channel or first.channel
    buses = tuple(replace(b, interface=iface, channel=chan) for b in config.buses)
    return replace(config, buses=buses)
