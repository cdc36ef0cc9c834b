"""CANopen master of one bus: TPDO mapping by SDO, NMT start and stop, heartbeat and EMCY.

At :meth:`CanopenMaster.start` (before any SYNC is sent) each node of the rig file is put in
PRE-OPERATIONAL, its TPDO mapping is read by SDO (``mapping: write``: first written from its
EDS by SDO) and must equal the EDS's, which the bus's decoder was built from (the same layouts
decode the recording again later); its producer heartbeat time (0x1017) is written, then it is
started by NMT and the master waits for a heartbeat saying OPERATIONAL. A mapping that differs
is refused naming the node, each TPDO as the node has it and as the EDS has it. Then each
mapped integer AI Input PV (0x7130/0x9130 sub i) whose EDS declares the node's own scaling
(CiA 404: 0x6131 sub i unit, 0x6132 sub i decimal digits; :mod:`rigdaq.canmodel.scaling`) has both
read by SDO and compared with the EDS entry's ``Unit`` and ``Factor``, which the decoder uses: a
difference is refused naming the node, the input, what the node has and what the EDS has; the
outcome lands in the node's health record (``scaling``: checked, not reported by the node, not
in the EDS).

While the acquisition runs, the node's heartbeats (its NMT state) and EMCY messages land in
the link-health record (:class:`rigdaq.bus.health.NodeHealth`); :meth:`CanopenMaster.check`
(on every poll) marks a node whose heartbeat stopped for its timeout. An EMCY reporting an
error, a lost heartbeat or a node leaving OPERATIONAL is a node fault: the live limits stop
the run naming the node (:func:`rigdaq.sequence.limits.rig_limits`). :meth:`stop` puts every
node back in PRE-OPERATIONAL (no more PDOs; SDO still answers).

The master uses its own bus instance (python-can allows one notifier per bus), filtered to the
nodes' heartbeat, EMCY and SDO responses, so canopen's receive thread never sees the PDOs.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable

import can
import canopen
from can.typechecking import CanFilter
from canopen.emcy import EmcyError
from canopen.nmt import NMT_STATES, NmtError

from rigdaq.bus.health import LinkHealth, NodeHealth
from rigdaq.canmodel.pdo import CanopenNode, Tpdo, tpdos_of
from rigdaq.canmodel.scaling import NOT_IN_EDS, NOT_REPORTED, check, scaling_objects
from rigdaq.config.can import BusConfig
from rigdaq.errors import BusError

__all__ = ["SDO_TIMEOUT", "CanopenMaster"]

#: [s] an SDO request waits this long for the node's answer (twice, then gives up).
SDO_TIMEOUT = 2.0
_OPERATIONAL = 5
#: SDO abort codes saying the object or subindex does not exist (CiA 301): scaling not reported.
_NOT_IN_OD = (0x06020000, 0x06090011)
_ERRORS = (canopen.SdoAbortedError, canopen.SdoCommunicationError, NmtError, can.CanError, KeyError)


def _filters(nodes: tuple[CanopenNode, ...]) -> list[CanFilter]:
    ids = [base + n.node_id for n in nodes for base in (0x080, 0x580, 0x700)]
    return [CanFilter(can_id=i, can_mask=0x7FF, extended=False) for i in ids]


class CanopenMaster:
    """The CANopen nodes of one bus, managed (see the module docstring).

    Parameters
    ----------
    cfg : BusConfig
        The bus, with its ``canopen`` nodes.
    opener : callable
        ``BusConfig -> can.BusABC`` (the acquisition's).
    health : LinkHealth
        Where each node's record goes.
    """

    def __init__(
        self, cfg: BusConfig, opener: Callable[[BusConfig], can.BusABC], health: LinkHealth
    ) -> None:
        self.cfg, self.opener, self.health = cfg, opener, health
        self.network: canopen.Network | None = None
        self.nodes: dict[str, canopen.RemoteNode] = {}
        self._heard: dict[str, float] = {}
        self._lock = threading.Lock()
        self._running = False
        for n in cfg.canopen:
            health.node(n.name, cfg.name, n.node_id)

    def _where(self, node: CanopenNode) -> str:
        return f"CANopen node {node.name} (id {node.node_id}) on bus {self.cfg.name!r}"

    def start(self) -> None:
        """Configure and start every node (BusError naming the node if one does not answer
        or its mapping differs from its EDS's)."""
        bus = self.opener(self.cfg)
        bus.set_filters(_filters(self.cfg.canopen))
        self.network = canopen.Network(bus)
        self.network.connect()
        try:
            for n in self.cfg.canopen:
                self._configure(n)
            for n in self.cfg.canopen:
                self._start(n)
        except BaseException:
            self.stop()
            raise
        self._running = True

    def _configure(self, n: CanopenNode) -> None:
        assert self.network is not None
        node = canopen.RemoteNode(n.node_id, n.object_dictionary())
        node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT
        self.network.add_node(node)
        self.nodes[n.name] = node
        h = self.health.node(n.name)
        node.nmt.add_heartbeat_callback(functools.partial(self._on_heartbeat, h))
        node.emcy.add_callback(functools.partial(self._on_emcy, h))
        try:
            node.nmt.state = "PRE-OPERATIONAL"
            if n.mapping == "write":
                node.tpdo.read(from_od=True)
                node.tpdo.save()
            node.tpdo.read()
            got = tpdos_of(node.tpdo)
            node.sdo[0x1017].raw = max(1, round(n.heartbeat * 1000))
        except _ERRORS as exc:
            raise BusError(f"{self._where(n)}: {type(exc).__name__}: {exc}") from exc
        h.tpdos = [t.describe() for t in got]
        if got != n.tpdos:
            node_has = "; ".join(t.describe() for t in got)
            eds_has = "; ".join(t.describe() for t in n.tpdos)
            raise BusError(
                f"{self._where(n)}: its TPDO mapping ({node_has}) is not the one of "
                f"{n.eds.name} ({eds_has}); give its mapping in the EDS/DCF, or mapping: write"
            )
        h.scaling = self._check_scaling(n, node, got)

    def _read_scaling(
        self, n: CanopenNode, node: canopen.RemoteNode, index: int, sub: int
    ) -> int | str:
        """Object ``index`` sub ``sub`` read by SDO; NOT_IN_EDS where the EDS does not declare
        it, NOT_REPORTED where the node answers that it does not exist."""
        if sub not in getattr(node.object_dictionary.get(index), "subindices", {}):
            return NOT_IN_EDS
        try:
            return int(node.sdo[index][sub].raw)
        except canopen.SdoAbortedError as exc:
            if exc.code in _NOT_IN_OD:
                return NOT_REPORTED
            raise BusError(f"{self._where(n)}: SDO read of 0x{index:04X}sub{sub}: {exc}") from exc
        except _ERRORS as exc:
            raise BusError(
                f"{self._where(n)}: SDO read of 0x{index:04X}sub{sub}: {type(exc).__name__}: {exc}"
            ) from exc

    def _check_scaling(
        self, n: CanopenNode, node: canopen.RemoteNode, got: tuple[Tpdo, ...]
    ) -> str:
        """Each mapped input's scaling on the node against the EDS's (module docstring): the
        health record's text, or BusError naming the node and input where they differ."""
        results: dict[str, str] = {}
        for e in (e for t in got if t.enabled for e in t.entries):
            objs = scaling_objects(e)
            if objs is None:
                results[e.name] = NOT_IN_EDS
                continue
            (ui, us), (di, ds) = objs
            try:
                unit, digits = (self._read_scaling(n, node, i, s) for i, s in objs)
                results[e.name] = check(e, unit, digits, n.eds.name)
            except ValueError as exc:
                raise BusError(
                    f"{self._where(n)}: input {e.name} (0x{e.index:04X}sub{e.subindex}, its "
                    f"scaling 0x{ui:04X}sub{us} and 0x{di:04X}sub{ds}): {exc}; set the node's "
                    "scaling back (SDO, the vendor's tool) or give the EDS the node's"
                ) from exc
        texts = set(results.values())
        if len(texts) == 1:
            return texts.pop()
        return "; ".join(f"{name}: {text}" for name, text in results.items())

    def _start(self, n: CanopenNode) -> None:
        node = self.nodes[n.name]
        deadline = time.monotonic() + n.heartbeat_timeout
        try:
            node.nmt.state = "OPERATIONAL"
            while node.nmt.wait_for_heartbeat(max(0.0, deadline - time.monotonic())) != (
                "OPERATIONAL"
            ):
                if time.monotonic() > deadline:
                    raise NmtError("no heartbeat saying OPERATIONAL after NMT start")
        except _ERRORS as exc:
            raise BusError(f"{self._where(n)}: {type(exc).__name__}: {exc}") from exc
        with self._lock:
            self._heard[n.name] = time.monotonic()

    def _on_heartbeat(self, h: NodeHealth, state: int) -> None:
        was = h.state
        h.state = NMT_STATES.get(state, f"0x{state:02X}")
        h.heartbeats += 1
        with self._lock:
            self._heard[h.name] = time.monotonic()
            running = self._running
        if running and was == "OPERATIONAL" and state != _OPERATIONAL:
            self.health.node_fault(h.name, f"left OPERATIONAL (heartbeat says {h.state})")

    def _on_emcy(self, h: NodeHealth, e: EmcyError) -> None:
        text = e.get_desc()
        h.emcy.append({"code": f"0x{e.code:04X}", "register": e.register, "text": text})
        if e.code & 0xFF00:  # 0x00xx: error reset / no error
            self.health.node_fault(
                h.name,
                f"EMCY 0x{e.code:04X} ({text or 'no description'}), register 0x{e.register:02X}",
            )

    def check(self) -> None:
        """Mark nodes whose heartbeat has been silent for longer than their timeout."""
        if not self._running:
            return
        now = time.monotonic()
        for n in self.cfg.canopen:
            with self._lock:
                silent = now - self._heard.get(n.name, now)
                lost = silent > n.heartbeat_timeout
                if lost:
                    self._heard[n.name] = now
            if lost:
                h = self.health.node(n.name)
                h.heartbeat_lost += 1
                self.health.node_fault(
                    n.name,
                    f"heartbeat lost: none for {silent:.2f} s (timeout {n.heartbeat_timeout:g} s)",
                )

    def stop(self) -> None:
        """Every node to PRE-OPERATIONAL, then the master's bus shut down (idempotent)."""
        self._running = False
        network, self.network = self.network, None
        if network is None:
            return
        for node in self.nodes.values():
            try:
                node.nmt.state = "PRE-OPERATIONAL"
            except can.CanError as exc:
                self.health.bus(self.cfg.name).last_error = f"NMT stop of node {node.id}: {exc}"
        self.nodes = {}
        network.disconnect()
