"""CANopen TPDO mappings as DBC messages, so PDOs go through the same block decoder as DBC frames.

A CANopen node's transmit PDOs are described by its object dictionary (an EDS or DCF file):
the communication parameters 0x1800 + n (COB-ID, transmission type) and the mapping
parameters 0x1A00 + n (which objects, how many bits each, in order from bit 0, little-endian).
:func:`read_eds` reads that mapping from the file (parsed and checked by
:mod:`rigdaq.canmodel.eds`), and :class:`Tpdo` is the same mapping read from the node by SDO
(:mod:`rigdaq.bus.canopen`); :func:`pdo_messages` turns a mapping into cantools messages (one
per enabled TPDO, named ``NODE_TPDOn``, one signal per mapped object, its unit and scale from
the EDS's ``Unit`` and ``Factor`` keys), which :func:`with_pdos` adds to the bus's DBC, so that
:class:`rigdaq.canmodel.codec.BlockDecoder` compiles and decodes them like any message, and
acquisition, alignment and recording do not change.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cantools
from cantools.database.can import Message
from cantools.database.conversion import BaseConversion

from rigdaq.canmodel.eds import eds_error, eds_object_dictionary, eds_text, od_value
from rigdaq.errors import ConfigError

__all__ = [
    "SYNC_COB_ID",
    "CanopenNode",
    "PdoEntry",
    "Tpdo",
    "pdo_messages",
    "read_eds",
    "read_eds_text",
    "service_messages",
    "signal_name",
    "tpdos_of",
    "unique_names",
    "with_pdos",
]

#: The SYNC object's default COB-ID (CiA 301, object 0x1005).
SYNC_COB_ID = 0x80

# CiA 301 data types: (signed, float) of those a PDO entry may carry
_SIGNED = {0x02, 0x03, 0x04, 0x10, 0x12, 0x13, 0x14, 0x15}  # INTEGER8..64
_UNSIGNED = {0x01, 0x05, 0x06, 0x07, 0x16, 0x18, 0x19, 0x1A, 0x1B}  # BOOLEAN, UNSIGNED8..64
_FLOAT = {0x08: 32, 0x11: 64}  # REAL32, REAL64


@dataclass(frozen=True)
class PdoEntry:
    """One object mapped into a PDO: index, subindex, signal name, bits, CiA 301 data type,
    and the EDS's ``Factor`` and ``Unit`` (physical value = raw * factor)."""

    index: int
    subindex: int
    name: str
    bits: int
    data_type: int
    factor: float = 1.0
    unit: str = ""

    def __str__(self) -> str:
        return f"0x{self.index:04X}sub{self.subindex}:{self.bits}"


@dataclass(frozen=True)
class Tpdo:
    """One transmit PDO: its number (1-based), COB-ID, validity, transmission type (1-240:
    after every n-th SYNC; 254/255: event-driven) and mapped objects in order from bit 0."""

    number: int
    cob_id: int
    enabled: bool
    trans_type: int
    entries: tuple[PdoEntry, ...]

    @property
    def length(self) -> int:
        """Data bytes of the PDO frame."""
        return -(-sum(e.bits for e in self.entries) // 8)

    def describe(self) -> str:
        """One line: ``TPDO1 0x181 type 1 [0x9130sub1:32, 0x9130sub2:32]`` (or disabled)."""
        if not self.enabled:
            return f"TPDO{self.number} disabled"
        mapped = ", ".join(str(e) for e in self.entries)
        return f"TPDO{self.number} 0x{self.cob_id:03X} type {self.trans_type} [{mapped}]"


def signal_name(od_name: str) -> str:
    """The signal name of an object dictionary entry: its name with every run of characters
    other than letters, digits and ``_`` made one ``_`` (``AI Input PV 1`` -> ``AI_Input_PV_1``)."""
    return re.sub(r"\W+", "_", od_name).strip("_")


def unique_names(tpdos: tuple[Tpdo, ...]) -> tuple[Tpdo, ...]:
    """The TPDOs of one node with each mapped object named uniquely in the node: its
    :func:`signal_name` where no other object mapped in the node's TPDOs has that name, else
    that name with its index and subindex (``Input_6000sub1``, ``Input_6000sub2``: CiA 401
    arrays name every sub alike); an object mapped twice keeps one name."""
    objects: dict[str, set[tuple[int, int]]] = {}
    for e in (e for t in tpdos for e in t.entries):
        objects.setdefault(e.name, set()).add((e.index, e.subindex))

    def named(e: PdoEntry) -> PdoEntry:
        if len(objects[e.name]) == 1 and e.name:
            return e
        base = f"{e.name}_" if e.name else "object_"
        return dataclasses.replace(e, name=f"{base}{e.index:04X}sub{e.subindex}")

    return tuple(dataclasses.replace(t, entries=tuple(map(named, t.entries))) for t in tpdos)


def tpdos_of(pdo: object) -> tuple[Tpdo, ...]:
    """The mapping held by a canopen ``TPDO`` object after its ``read()`` (from the node by
    SDO, or ``from_od=True`` from the object dictionary), its objects named by
    :func:`unique_names`."""
    out = []
    for number, m in sorted(pdo.map.items()):  # type: ignore[attr-defined]
        entries = tuple(
            PdoEntry(
                index=v.index,
                subindex=v.subindex,
                name=signal_name(v.od.name),
                bits=v.length,
                data_type=v.od.data_type,
                factor=float(v.od.factor),
                unit=str(v.od.unit or ""),
            )
            for v in m.map
        )
        out.append(
            Tpdo(number, int(m.cob_id or 0), bool(m.enabled), int(m.trans_type or 0), entries)
        )
    return unique_names(tuple(out))


def read_eds(eds: Path, node_id: int) -> tuple[tuple[Tpdo, ...], int, Any]:
    """The TPDO mapping an EDS (or DCF: its ``ParameterValue`` where given) describes for node
    ``node_id``, its SYNC COB-ID (0x1005, 0x80 where absent) and its object dictionary, the file
    read once (:func:`eds_text`, :func:`eds_object_dictionary`); ConfigError naming the file where
    it cannot be read."""
    return read_eds_text(eds, eds_text(eds)[0], node_id)


def read_eds_text(eds: Path, text: str, node_id: int) -> tuple[tuple[Tpdo, ...], int, Any]:
    """:func:`read_eds` of the text ``text`` of file ``eds``."""
    import canopen

    od = eds_object_dictionary(text, eds, node_id)
    try:
        node = canopen.Network().add_node(node_id, od)
        node.tpdo.read(from_od=True)
    except Exception as exc:  # canopen's PDO reader, past _check_mapping's checks
        raise eds_error(eds, exc) from exc
    value = od_value(od, 0x1005)
    sync = value & 0x7FF if value is not None else SYNC_COB_ID
    return tpdos_of(node.tpdo), sync, od


def _signal(entry: PdoEntry, start: int, where: str) -> cantools.database.can.Signal:
    if entry.data_type in _FLOAT:
        if entry.bits != _FLOAT[entry.data_type]:
            raise ConfigError(where, str(entry), entry.bits, f"{_FLOAT[entry.data_type]} bits")
        is_float, signed = True, True
    elif entry.data_type in _SIGNED or entry.data_type in _UNSIGNED:
        is_float, signed = False, entry.data_type in _SIGNED
    else:
        raise ConfigError(
            where, str(entry), f"data type 0x{entry.data_type:04X}", "an integer or REAL object"
        )
    return cantools.database.can.Signal(
        name=entry.name,
        start=start,
        length=entry.bits,
        byte_order="little_endian",
        is_signed=signed,
        conversion=BaseConversion.factory(scale=entry.factor, offset=0.0, is_float=is_float),
        unit=entry.unit or None,
    )


def pdo_messages(node: str, tpdos: tuple[Tpdo, ...], where: str = "EDS") -> list[Message]:
    """The enabled TPDOs of node ``node`` as messages ``NODE_TPDOn`` sent by ``node``."""
    out = []
    for t in tpdos:
        if not t.enabled:
            continue
        signals, start = [], 0
        for e in t.entries:
            signals.append(_signal(e, start, f"{where} TPDO{t.number}"))
            start += e.bits
        out.append(
            Message(
                frame_id=t.cob_id,
                name=f"{node}_TPDO{t.number}",
                length=max(t.length, 0),
                signals=signals,
                senders=[node],
                is_extended_frame=t.cob_id > 0x7FF,
            )
        )
    return out


def _message(frame_id: int, name: str, length: int, *fields: tuple[str, int, int]) -> Message:
    signals = [cantools.database.can.Signal(n, start, bits) for n, start, bits in fields]
    return Message(frame_id=frame_id, name=name, length=length, signals=signals)


def service_messages(node: str, node_id: int) -> list[Message]:
    """The CANopen services of node ``node`` as messages: ``NODE_HEARTBEAT`` (0x700 + id, its
    NMT ``state``), ``NODE_EMCY`` (0x080 + id), ``NODE_SDO_TX`` and ``NODE_SDO_RX`` (0x580 /
    0x600 + id, the ``command`` byte), so their frames are known and counted, never unknown."""
    return [
        _message(0x700 + node_id, f"{node}_HEARTBEAT", 1, ("state", 0, 7), ("toggle", 7, 1)),
        _message(
            0x080 + node_id,
            f"{node}_EMCY",
            8,
            ("error_code", 0, 16),
            ("error_register", 16, 8),
            ("data", 24, 40),
        ),
        _message(0x580 + node_id, f"{node}_SDO_TX", 8, ("command", 0, 8)),
        _message(0x600 + node_id, f"{node}_SDO_RX", 8, ("command", 0, 8)),
    ]


def with_pdos(
    db: cantools.database.can.Database,
    messages: list[Message],
    sync_cob_id: int = SYNC_COB_ID,
) -> tuple[cantools.database.can.Database, str]:
    """The DBC with the CANopen messages added (each only where the DBC has no message of its
    id), and the name of the SYNC message: the DBC's message with id ``sync_cob_id`` where it
    has one, else a message ``SYNC`` (no data); an ``NMT`` message (id 0, command and node) is
    added too."""
    taken = {m.frame_id for m in db.messages if not m.is_extended_frame}
    sync = next((m.name for m in db.messages if m.frame_id == sync_cob_id), "SYNC")
    extra = [
        *messages,
        _message(sync_cob_id, sync, 0),
        _message(0x000, "NMT", 2, ("command", 0, 8), ("node", 8, 8)),
    ]
    added = [m for m in extra if m.is_extended_frame or m.frame_id not in taken]
    out = cantools.database.can.Database(
        messages=[*db.messages, *added], nodes=db.nodes, buses=db.buses, version=db.version
    )
    out.refresh()
    return out, sync


@dataclass(frozen=True)
class CanopenNode:
    """One CANopen node of a bus (rig file ``can.buses.NAME.canopen.nodes.NODE``).

    ``eds`` describes its objects and the TPDO mapping the rig expects (``tpdos``); at start
    the mapping is read from the node by SDO and must equal it (``mapping: read``), or is first
    written to the node by SDO (``mapping: write``). ``heartbeat`` [s] is written to the node's
    producer heartbeat time (0x1017); a node silent for ``heartbeat_timeout`` [s] is lost.
    """

    name: str
    node_id: int
    eds: Path
    tpdos: tuple[Tpdo, ...]
    mapping: str = "read"
    heartbeat: float = 0.1
    heartbeat_timeout: float = 1.0
    sync_cob_id: int = SYNC_COB_ID
    #: the EDS's text and encoding (:func:`eds_text`) as read when the rig was loaded, by path
    eds_read: tuple[Path, str, str] | None = dataclasses.field(
        default=None, repr=False, compare=False
    )

    def text(self) -> tuple[str, str]:
        """The EDS's text and encoding as read when the rig was loaded (where ``eds`` is still
        that file; else the file read now): what canopen parses and a recording carries."""
        if self.eds_read is not None and self.eds_read[0] == self.eds:
            return self.eds_read[1:]
        return eds_text(self.eds)

    @property
    def eds_encoding(self) -> str:
        """The encoding the EDS was read in (:data:`EDS_ENCODINGS`)."""
        return self.text()[1]

    def object_dictionary(self) -> Any:
        """A new canopen object dictionary of the node's EDS, from the text read when the rig
        was loaded (where ``eds`` is still that file; else the file is read)."""
        return eds_object_dictionary(self.text()[0], self.eds, self.node_id)

    def message(self, number: int) -> str:
        """The message name of TPDO ``number``."""
        return f"{self.name}_TPDO{number}"
