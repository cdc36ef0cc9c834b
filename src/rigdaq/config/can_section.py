"""The ``can:`` section of a rig or calibration rig file: buses (DBC, framing, CANopen nodes),
channels (with a two-point ``scale`` of amplifier digits) and the setpoint, and the check of
every reference against its bus's DBC."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.config._reader import Node, check_name
from rigdaq.config.can import BusConfig, CanConfig, ChannelSource, SetpointConfig
from rigdaq.config.canopen import canopen_bus, canopen_channels
from rigdaq.errors import ConfigError
from rigdaq.loadcell.units import CELL_UNITS, CellInput, cell_input

__all__ = ["ACTUATOR_UNITS", "DIGIT_UNITS", "check_dbc_references", "parse_can"]


def _cell_value(n: Node, key: str, value: Any) -> tuple[float, str]:
    """'<number> <unit>' with a cell unit (V/V, mV/V, uV/V, m/m, um/m, ue, N, kN)."""
    parts = str(value).split()
    if len(parts) != 2 or parts[1] not in CELL_UNITS or not _number(parts[0]):
        raise ConfigError(
            n.file, key, value, f"'<number> <unit>' with unit {', '.join(CELL_UNITS)}"
        )
    return float(parts[0]), parts[1]


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _two_point(n: Node) -> CellInput:
    """``scale: {digits: [d1, d2], value: [v1, v2]}``: amplifier digits to a cell quantity,
    value = v1 + (d - d1) (v2 - v1) / (d2 - d1), both values in units of one quantity."""
    n.only("digits", "value")
    digits, values = n.raw("digits"), n.raw("value")
    ok = isinstance(digits, list) and len(digits) == 2 and all(_number(str(d)) for d in digits)
    if not ok or float(digits[0]) == float(digits[1]):
        raise n.error("digits", "two different digit readings [d1, d2]")
    if not isinstance(values, list) or len(values) != 2:
        raise n.error("value", "two values [v1, v2] such as [0 mV/V, 2 mV/V]")
    (v1, u1), (v2, u2) = (_cell_value(n, n.key(f"value.{i}"), v) for i, v in enumerate(values))
    (q1, f1), (q2, f2) = CELL_UNITS[u1], CELL_UNITS[u2]
    if q1 != q2:
        raise n.error("value", f"two values of one quantity (got {q1} and {q2})")
    d1, d2 = float(digits[0]), float(digits[1])
    gain = (v2 * f2 - v1 * f1) / (d2 - d1)
    return CellInput(q1, gain, v1 * f1 - gain * d1)


def _framing(bus: Node) -> tuple[list[tuple[str, str]], list[tuple[str, str]], list[str]]:
    """``framing: {MESSAGE: {counter: SIGNAL} | {sync: SYNC_MESSAGE} | time}`` of one bus:
    (message, counter) pairs, (message, SYNC message) pairs, timed messages."""
    counters: list[tuple[str, str]] = []
    syncs: list[tuple[str, str]] = []
    timed: list[str] = []
    if not bus.has("framing"):
        return counters, syncs, timed
    node = bus.node("framing")
    for message in node.data:
        if node.data[message] == "time":
            timed.append(str(message))
            continue
        if not isinstance(node.data[message], dict) or len(node.data[message]) != 1:
            raise node.error(str(message), "time, {counter: SIGNAL} or {sync: MESSAGE}")
        m = node.node(str(message))
        m.only("counter", "sync")
        if m.has("counter"):
            counters.append((str(message), m.text("counter")))
        else:
            syncs.append((str(message), m.text("sync")))
    return counters, syncs, timed


def parse_can(n: Node, base: Path) -> CanConfig:
    """The ``can:`` section: sample rate, buses, channels and setpoint (``base``: the directory
    relative paths start from)."""
    n.only("sample_rate", "buses", "channels", "setpoint")
    buses_node = n.node("buses")
    buses = []
    for name in buses_node.data:
        check_name(n.file, buses_node.key(str(name)), name, "bus name")
        buses.append(_bus(buses_node.node(str(name)), str(name), base))
    if not buses:
        raise n.error("buses", "at least one bus")
    names = tuple(b.name for b in buses)
    ch_node = n.node("channels")
    channels = []
    for cname in ch_node.data:
        check_name(n.file, ch_node.key(str(cname)), cname, "channel name")
        channels.append(_channel(ch_node.node(str(cname)), str(cname), names))
    channels = canopen_channels(n.file, buses, channels)
    sp = n.node("setpoint")
    sp.only("bus", "message", "rate")
    return CanConfig(
        buses=tuple(buses),
        channels=tuple(channels),
        setpoint=SetpointConfig(
            bus=sp.text("bus", choices=names),
            message=sp.text("message"),
            rate=sp.quantity("rate", "frequency", positive=True),
        ),
        sample_rate=n.quantity("sample_rate", "frequency", positive=True),
    )


def _bus(b: Node, name: str, base: Path) -> BusConfig:
    """One bus: interface, channel, bitrate, DBC, framing and its CANopen nodes."""
    b.only("interface", "channel", "bitrate", "fd", "dbc", "framing", "produce_sync", "canopen")
    dbc = b.existing_file("dbc", base, "DBC file")
    if dbc is None:
        raise b.error("dbc", "a DBC file")
    bitrate = b.quantity("bitrate", "bitrate", positive=True)
    counters, syncs, timed = _framing(b)
    nodes, pdo_decoder, pdo_syncs = canopen_bus(b, base, dbc)
    return BusConfig(
        name=name,
        interface=b.text("interface", choices=_interfaces()),
        channel=str(b.raw("channel")),
        bitrate=int(bitrate),
        fd=b.flag("fd", False),
        dbc=dbc,
        counters=tuple(counters),
        decoder=pdo_decoder or BlockDecoder.cached(dbc),
        syncs=tuple(syncs + pdo_syncs),
        timed=tuple(timed),
        produce_sync=b.text("produce_sync", default=""),
        canopen=nodes,
    )


def _channel(c: Node, name: str, buses: tuple[str, ...]) -> ChannelSource:
    """One channel: the signal of a message on one of ``buses``, with its two-point ``scale``."""
    c.only("bus", "message", "signal", "scale")
    source = ChannelSource(
        name=name,
        bus=c.text("bus", choices=buses),
        message=c.text("message"),
        signal=c.text("signal"),
    )
    if c.has("scale"):
        source = dataclasses.replace(source, input=_two_point(c.node("scale")))
    return source


def _interfaces() -> tuple[str, ...]:
    """python-can's interface names (``can.interfaces.VALID_INTERFACES``)."""
    from can.interfaces import VALID_INTERFACES

    return tuple(sorted(VALID_INTERFACES))


def check_dbc_references(path: Path, can_cfg: CanConfig, cells: Sequence[str] = ()) -> CanConfig:
    """Every channel, counter and the setpoint must name a message and signal of its bus's DBC
    (by name where unique, else by key, id or NODE.NAME) that rigdaq can decode, each cell's
    signal a cell unit (or digits with a ``scale``) and the actuator's its SI unit; returns the
    configuration with each cell's input taken from its unit."""
    refs: list[tuple[str, str, str, str | None]] = [
        (f"can.channels.{c.name}", c.bus, c.message, c.signal) for c in can_cfg.channels
    ]
    refs += [
        (f"can.buses.{b.name}.framing.{m}", b.name, m, sig)
        for b in can_cfg.buses
        for m, sig in b.counters
    ]
    refs += [
        (f"can.buses.{b.name}.framing.{m}", b.name, m, None) for b in can_cfg.buses for m in b.timed
    ]
    for b in can_cfg.buses:
        if b.produce_sync:
            refs.append((f"can.buses.{b.name}.produce_sync", b.name, b.produce_sync, None))
        for m, sync in b.syncs:
            refs.append((f"can.buses.{b.name}.framing.{m}", b.name, m, None))
            refs.append((f"can.buses.{b.name}.framing.{m}.sync", b.name, sync, None))
    refs.append(("can.setpoint", can_cfg.setpoint.bus, can_cfg.setpoint.message, None))
    units: dict[str, str] = {}
    for key, bus, message, signal in refs:
        dec = can_cfg.bus(bus).codec()
        try:
            layout = dec.resolve(message, signal)
        except ConfigError as exc:
            why = f"a message of bus {bus}'s DBC rigdaq can decode ({exc})"
            raise ConfigError(path, f"{key}.message", message, why) from None
        if signal is not None and signal not in [s.name for s in layout.signals]:
            raise ConfigError(path, f"{key}.signal", signal, f"a signal of message {layout.key}")
        if signal is not None:
            units[key] = layout.signal(signal).unit
    channels = []
    for c in can_cfg.channels:
        unit = units[f"can.channels.{c.name}"]
        where = f"can.channels.{c.name}.signal"
        source, hint = _signal_source(can_cfg.bus(c.bus), c.message)
        what = f"{c.message}.{c.signal} of {source}, unit {unit!r}"
        if c.name in cells and c.input == CellInput():
            if unit not in CELL_UNITS:
                units_ok = ", ".join(CELL_UNITS)
                raise ConfigError(path, where, what, f"a cell unit ({units_ok}){hint} or a scale")
            c = dataclasses.replace(c, input=cell_input(unit))
        elif c.name in cells and unit not in DIGIT_UNITS:
            raise ConfigError(path, where, what, f"digits (unit {DIGIT_UNITS}) for a scale")
        elif c.name in ACTUATOR_UNITS and unit != ACTUATOR_UNITS[c.name]:
            raise ConfigError(path, where, what, f"unit {ACTUATOR_UNITS[c.name]!r}")
        channels.append(c)
    return dataclasses.replace(can_cfg, channels=tuple(channels))


def _signal_source(bus: BusConfig, message: str) -> tuple[str, str]:
    """Where the signals of ``message`` on ``bus`` come from, for an error: the EDS of the
    CANopen node whose TPDO it is (with where its unit goes), else the bus's DBC."""
    for n in bus.canopen:
        if any(message == n.message(t.number) for t in n.tpdos):
            keys = ", in the EDS entry's Unit and Factor keys (Unit=mV/V, Factor=0.000001)"
            return f"{n.eds.name} (CANopen node {n.name})", keys
    return bus.dbc.name, ""


#: DBC units of an amplifier's raw digits, the only ones a two-point ``scale`` applies to.
DIGIT_UNITS = ("", "digits", "digit", "counts", "-")
#: The actuator channels pass through unconverted: their DBC unit must be the SI one.
ACTUATOR_UNITS = {"displacement": "m", "actuator_force": "N"}
