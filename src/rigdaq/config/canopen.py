"""The CANopen part of a rig file's bus: nodes described by their EDS, their TPDOs as messages.

```yaml
can:
  buses:
    rig:
      dbc: canopen-actuator.dbc        # the other frames of the bus (actuator, setpoint)
      canopen:
        nodes:
          AMP1: {id: 1, eds: amp404.eds, heartbeat: 100 ms, heartbeat_timeout: 1 s}
          AMP2: {id: 2, eds: amp404.eds, mapping: write}
  channels:
    L1: {bus: rig, message: AMP1, signal: AI_Input_PV_1}   # a node and a mapped object
```

Each node's TPDO mapping is read from its EDS (:func:`rigdaq.canmodel.pdo.read_eds`); its enabled
TPDOs become messages ``NODE_TPDOn`` of the bus's decoder, framed by the SYNC (the DBC's
message with the SYNC COB-ID, else a message ``SYNC`` added), so they are decoded and aligned
like DBC messages. A channel names the node as its ``message`` and the mapped object's name as
its ``signal``; it is bound to the TPDO carrying that object, which must be synchronous
(transmission type 1: sent after every SYNC).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.dbc import load_dbc
from rigdaq.canmodel.eds import eds_text, od_value
from rigdaq.canmodel.pdo import (
    CanopenNode,
    Tpdo,
    pdo_messages,
    read_eds_text,
    service_messages,
    with_pdos,
)
from rigdaq.canmodel.scaling import NOT_IN_EDS, check, digits_of, scaling_objects, unit_code
from rigdaq.config._reader import Node, check_name
from rigdaq.config.can import BusConfig, ChannelSource
from rigdaq.errors import ConfigError

__all__ = ["MAPPING_MODES", "canopen_bus", "canopen_channels"]

#: ``mapping: read`` (the node's TPDO mapping, read by SDO, must equal the EDS's) or ``write``
#: (the EDS's mapping is written to the node by SDO at start, then read back).
MAPPING_MODES = ("read", "write")


def _node(n: Node, name: str, base: Path) -> CanopenNode:
    n.only("id", "eds", "mapping", "heartbeat", "heartbeat_timeout")
    node_id = n.integer("id")
    if not 1 <= node_id <= 127:
        raise n.error("id", "a CANopen node id 1..127")
    eds = n.existing_file("eds", base, "EDS file")
    if eds is None:
        raise n.error("eds", "an EDS file describing the node")
    text, encoding = eds_text(eds)
    tpdos, sync, od = read_eds_text(eds, text, node_id)
    _check_eds_scaling(eds, od, tpdos)
    heartbeat = n.quantity("heartbeat", "time", default=0.1, positive=True)
    timeout = n.quantity("heartbeat_timeout", "time", default=max(1.0, 3 * heartbeat))
    if timeout <= heartbeat:
        raise n.error("heartbeat_timeout", f"a time longer than the heartbeat ({heartbeat:g} s)")
    return CanopenNode(
        name=name,
        node_id=node_id,
        eds=eds,
        tpdos=tpdos,
        mapping=n.text("mapping", default="read", choices=MAPPING_MODES),
        heartbeat=heartbeat,
        heartbeat_timeout=timeout,
        sync_cob_id=sync,
        eds_read=(eds, text, encoding),
    )


def _check_eds_scaling(eds: Path, od: Any, tpdos: tuple[Tpdo, ...]) -> None:
    """An EDS or DCF whose own CiA 404 scaling of a mapped input (0x6131 unit, 0x6132 digits
    sub i; :mod:`rigdaq.canmodel.scaling`) disagrees with that input's ``Unit`` and ``Factor``,
    which the decoder uses, is refused naming both: a node configured from the file would be
    refused at start, and ``rigdaq check`` says so before any bus is opened."""
    for e in (e for t in tpdos if t.enabled for e in t.entries):
        objs = scaling_objects(e)
        if objs is None:
            continue
        (ui, us), (di, ds) = objs
        held = [od_value(od, index, sub) for index, sub in objs]
        unit, digits = (NOT_IN_EDS if v is None else v for v in held)
        try:
            check(e, unit, digits, eds.name)
        except ValueError:
            given = [
                "unit not given" if isinstance(unit, str) else f"unit 0x{unit:08X}",
                "digits not given" if isinstance(digits, str) else f"{digits} digits",
            ]
            want = digits_of(e.factor)
            raise ConfigError(
                eds,
                f"0x{ui:04X}sub{us}, 0x{di:04X}sub{ds}",
                ", ".join(given),
                f"unit 0x{unit_code(e.unit):08X} ({e.unit}), "
                + (f"factor {e.factor:g}" if want is None else f"{want} digits")
                + f": the Unit and Factor of {e.name} (0x{e.index:04X}sub{e.subindex}) in "
                "this file, which rigdaq decodes with",
            ) from None


def _node_messages(bus: str, nodes: list[CanopenNode]) -> list[Any]:
    """The TPDO and service messages of ``nodes``; ConfigError naming the EDS where two of
    them share a COB-ID (a decoder would keep one and decode the other's frames as it)."""
    out: list[Any] = []
    for n in nodes:
        for m in (*pdo_messages(n.name, n.tpdos, str(n.eds)), *service_messages(n.name, n.node_id)):
            other = next((o for o in out if o.frame_id == m.frame_id), None)
            if other is not None:
                raise ConfigError(
                    n.eds,
                    f"node {n.name}",
                    f"{m.name} COB-ID 0x{m.frame_id:03X}",
                    f"a COB-ID no other message of bus {bus} has ({other.name} has it)",
                )
            out.append(m)
    return out


def canopen_bus(
    b: Node, base: Path, dbc: Path
) -> tuple[tuple[CanopenNode, ...], BlockDecoder | None, list[tuple[str, str]]]:
    """The CANopen nodes of bus node ``b`` (key ``canopen``), the bus's decoder with their
    TPDO messages added to DBC ``dbc``, and the (TPDO message, SYNC message) framing pairs of
    their synchronous TPDOs; ``((), None, [])`` for a bus without CANopen nodes."""
    if not b.has("canopen"):
        return (), None, []
    co = b.node("canopen")
    co.only("nodes")
    nodes_node = co.node("nodes")
    nodes: list[CanopenNode] = []
    for name in nodes_node.data:
        check_name(b.file, nodes_node.key(str(name)), name, "CANopen node name")
        node = _node(nodes_node.node(str(name)), str(name), base)
        if any(o.node_id == node.node_id for o in nodes):
            raise nodes_node.node(str(name)).error("id", "a node id no other node of the bus has")
        if nodes and node.sync_cob_id != nodes[0].sync_cob_id:
            raise ConfigError(
                node.eds,
                "0x1005",
                hex(node.sync_cob_id),
                f"the SYNC COB-ID of node {nodes[0].name}",
            )
        nodes.append(node)
    if not nodes:
        raise co.error("nodes", "at least one CANopen node")
    messages = _node_messages(b.path.rsplit(".", 1)[-1], nodes)
    db, sync = with_pdos(load_dbc(dbc), messages, nodes[0].sync_cob_id)
    syncs = [
        (n.message(t.number), sync)
        for n in nodes
        for t in n.tpdos
        if t.enabled and t.trans_type == 1
    ]
    decoder = BlockDecoder(db)
    decoder.path = f"{dbc} + {', '.join(sorted({n.eds.name for n in nodes}))}"
    return tuple(nodes), decoder, syncs


def canopen_channels(
    file: Path, buses: list[BusConfig], channels: list[ChannelSource]
) -> list[ChannelSource]:
    """The channels with each one naming a CANopen node bound to the TPDO message carrying
    its object (ConfigError where no enabled TPDO maps it, or that TPDO is not synchronous)."""
    nodes = {(b.name, n.name): n for b in buses for n in b.canopen}
    out = []
    for c in channels:
        node = nodes.get((c.bus, c.message))
        if node is None:
            out.append(c)
            continue
        key = f"can.channels.{c.name}.signal"
        mapped = [(t, e) for t in node.tpdos if t.enabled for e in t.entries]
        found = [t for t, e in mapped if e.name == c.signal]
        if not found:
            names = ", ".join(e.name for _, e in mapped) or "none"
            raise ConfigError(
                file,
                key,
                c.signal,
                f"an object mapped in a TPDO of node {node.name} in {node.eds} ({names})",
            )
        tpdo = found[0]
        if tpdo.trans_type != 1:
            raise ConfigError(
                file,
                key,
                f"{c.signal} in {tpdo.describe()} of {node.eds.name}",
                "a TPDO of transmission type 1 (synchronous, sent after every SYNC)",
            )
        out.append(dataclasses.replace(c, message=node.message(tpdo.number)))
    return out
