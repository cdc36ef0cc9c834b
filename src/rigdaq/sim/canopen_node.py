"""CANopen twin: CiA 404-style measuring nodes served with canopen's ``LocalNode``.

:class:`SimulatedNode` is one node on a python-can bus: canopen's SDO server over the object
dictionary of its EDS (so the master reads, or writes, its TPDO mapping by SDO), its NMT state
(boot-up message, then PRE-OPERATIONAL; PDOs only while OPERATIONAL), its heartbeat producer
(0x1017), EMCY on a fault; its TPDO frames are encoded from the mapping its object dictionary
holds now (an SDO write of a new mapping changes them), through the same DBC-style layouts the
acquisition decodes (:func:`rigdaq.canmodel.pdo.pdo_messages`).

:class:`CanopenAmplifiers` is the amplifier twin the virtual rig uses for a rig file with
CANopen nodes (``rigs/amp-canopen.yaml``): each sample is a SYNC frame, then every OPERATIONAL
node's TPDOs with its cells' simulated values in their unit; :class:`NodeFault` schedules an
EMCY or a silenced heartbeat. In real time (a separate process, ``python -m
rigdaq.sim.canopen_node RIG``) :meth:`SimulatedNode.serve` answers each SYNC on the bus itself,
with the known values of :func:`pattern`.
"""

from __future__ import annotations

import argparse
import signal
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import can
import canopen
import cantools
import numpy as np
from can.typechecking import CanFilter
from numpy.typing import NDArray

from rigdaq.bus.open import open_bus
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.pdo import CanopenNode, pdo_messages, tpdos_of
from rigdaq.config.can import CanConfig, on_channel
from rigdaq.loadcell.bridge import BridgeType, strain_from_ratio
from rigdaq.loadcell.units import CellInput

__all__ = ["CanopenAmplifiers", "NodeFault", "SimulatedNode", "main", "pattern"]

#: EMCY error code a twin sends for a fault without one: 0x5000, device hardware (CiA 301).
EMCY_HARDWARE = 0x5000


def pattern(node_id: int, subindex: int, n: int) -> int:
    """The raw value a served node sends for input ``subindex`` after its ``n``-th SYNC
    (0-based): ``1000 n + 100 subindex + node_id``, wrapped into the int32 range, so a test
    can check every value and its sample number."""
    return (1000 * n + 100 * subindex + node_id + 2**31) % 2**32 - 2**31


class SimulatedNode:
    """One CANopen node on ``bus`` (see the module docstring); ``close`` shuts ``bus`` down."""

    def __init__(self, spec: CanopenNode, bus: can.BusABC) -> None:
        self.spec = spec
        self.local = canopen.LocalNode(spec.node_id, spec.object_dictionary())
        ids = [0x000, 0x600 + spec.node_id, spec.sync_cob_id]
        bus.set_filters([CanFilter(can_id=i, can_mask=0x7FF, extended=False) for i in ids])
        self.bus = bus
        self.network = canopen.Network(bus)
        self.network.add_node(self.local)
        self.network.connect()
        self.local.add_write_callback(self._written)
        self._encoder: tuple[BlockEncoder, list[tuple[str, list[str]]]] | None = None
        self._lock = threading.Lock()
        self.syncs = 0
        self._values: Callable[[int], Mapping[str, float]] | None = None
        self.local.nmt.state = "PRE-OPERATIONAL"  # boot-up message; heartbeat from 0x1017

    @property
    def state(self) -> str:
        """The node's NMT state."""
        return self.local.nmt.state

    def _written(self, index: int, **_: object) -> None:
        if 0x1800 <= index < 0x1C00:  # a PDO parameter: layouts from the new mapping
            with self._lock:
                self._encoder = None

    def _layouts(self) -> tuple[BlockEncoder, list[tuple[str, list[str]]]]:
        with self._lock:
            if self._encoder is None:
                self.local.tpdo.read()
                msgs = pdo_messages(self.spec.name, tpdos_of(self.local.tpdo), str(self.spec.eds))
                db = cantools.database.can.Database(messages=msgs)
                db.refresh()
                self._encoder = (
                    BlockEncoder(db),
                    [(m.name, [s.name for s in m.signals]) for m in msgs],
                )
            return self._encoder

    def frames(
        self, values: Mapping[str, NDArray[np.float64]], n: int, timestamps: NDArray | None = None
    ) -> list[list[can.Message]]:
        """The TPDO frames of ``n`` samples, one list of n per enabled TPDO, from physical
        ``values`` per signal (0 where absent); none unless the node is OPERATIONAL."""
        if self.state != "OPERATIONAL":
            return []
        encoder, messages = self._layouts()
        zero = np.zeros(n)
        return [
            encoder.encode_frames(
                name,
                {s: values.get(s, zero) for s in signals},
                timestamps=timestamps,
                saturate=True,
            )
            for name, signals in messages
        ]

    def emcy(self, code: int = EMCY_HARDWARE, register: int = 0x01) -> None:
        """Report a fault: error register 0x1001 set, an EMCY message sent."""
        self.local.set_data(0x1001, 0, bytes([register]))
        self.local.emcy.send(code, register)

    def silence(self) -> None:
        """Stop the heartbeat (the node hangs; its master loses it)."""
        self.local.nmt.stop_heartbeat()

    def serve(self, values: Callable[[int], Mapping[str, float]]) -> None:
        """Real time: after each SYNC on the bus, while OPERATIONAL, send the TPDOs with
        ``values(n)`` (physical value per signal) of the n-th SYNC (0-based)."""
        self._values = values
        self.network.subscribe(self.spec.sync_cob_id, self._on_sync)

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        n, self.syncs = self.syncs, self.syncs + 1
        if self._values is None:
            return
        one = {k: np.array([v]) for k, v in self._values(n).items()}
        for frames in self.frames(one, 1):
            with self.network.send_lock:
                self.bus.send(frames[0])

    def close(self) -> None:
        """Heartbeat stopped, bus shut down (idempotent)."""
        if self.network.bus is None:
            return
        self.local.nmt.stop_heartbeat()
        self.network.disconnect()


@dataclass(frozen=True)
class NodeFault:
    """At ``sample``, node ``node`` sends an EMCY (``kind="emcy"``, with ``code``), stops its
    heartbeat (``kind="heartbeat"``) or misses ``count`` SYNCs (``kind="sync"``: no TPDOs for
    samples ``sample`` .. ``sample + count - 1``)."""

    node: str
    sample: int
    kind: str = "emcy"
    code: int = EMCY_HARDWARE
    count: int = 1


class CanopenAmplifiers:
    """The CANopen nodes of a rig's CAN section, simulated for the virtual rig.

    Parameters
    ----------
    config : CanConfig
        The rig's CAN section (already moved to the bus the rig runs on); each bus with
        CANopen nodes gets one bus instance per node, opened here and closed by :meth:`close`.
    cells : sequence of str
        The rig's cells, front X1..Z3 then rear X1..Z3: the columns of the readings.
    gauge_factor, poisson, bridge : float, float, str
        The bridges' wiring (a strain-unit input reports the strain of the ratio).
    faults : iterable of NodeFault
        Node faults on schedule (more with :meth:`inject`).
    """

    lead = 1  # the SYNC frame heads each sample
    released_by: frozenset[tuple[int, bool]] = frozenset()  # the twin sends its own SYNC
    paced = False  # synchronous TPDOs: the whole sample leaves behind its SYNC

    def __init__(
        self,
        config: CanConfig,
        cells: Sequence[str],
        gauge_factor: float,
        poisson: float,
        bridge: BridgeType = "full-poisson",
        faults: Sequence[NodeFault] = (),
    ) -> None:
        self.gauge_factor, self.poisson, self.bridge = gauge_factor, poisson, bridge
        self.nodes: dict[str, SimulatedNode] = {}
        self._faults = list(faults)
        index = {c: i for i, c in enumerate(cells)}
        owner = {
            n.message(t.number): n.name for b in config.buses for n in b.canopen for t in n.tpdos
        }
        #: COB-ID -> message name of every enabled TPDO (what the frame faults name)
        self.messages = {
            t.cob_id: n.message(t.number)
            for b in config.buses
            for n in b.canopen
            for t in n.tpdos
            if t.enabled
        }
        # per node: (signal, cell index, input) of its cells
        self.cells: dict[str, list[tuple[str, int, CellInput]]] = {}
        try:
            for b in config.buses:
                for spec in b.canopen:
                    self.nodes[spec.name] = SimulatedNode(spec, open_bus(b))
        except BaseException:
            self.close()
            raise
        for c in config.channels:
            if c.message in owner and c.name in index:
                self.cells.setdefault(owner[c.message], []).append(
                    (c.signal, index[c.name], c.input)
                )
        first = next(n for b in config.buses for n in b.canopen)
        self.sync_id = first.sync_cob_id

    def inject(self, fault: NodeFault) -> None:
        """Schedule a node fault."""
        self._faults.append(fault)

    def _fire(self, sample: NDArray[np.int64]) -> None:
        due = [f for f in self._faults if f.kind != "sync" and f.sample <= int(sample[-1])]
        self._faults = [f for f in self._faults if f not in due]
        for f in due:
            node = self.nodes[f.node]
            if f.kind == "heartbeat":
                node.silence()
            else:
                node.emcy(f.code)

    def _missed(self, node: str, sample: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Samples whose SYNC node ``node`` misses."""
        out = np.zeros(sample.size, bool)
        for f in self._faults:
            if f.kind == "sync" and f.node == node:
                out |= (sample >= f.sample) & (sample < f.sample + f.count)
        return out

    def frames(
        self,
        sample: NDArray[np.int64],
        ratios: NDArray[np.float64],
        forces: NDArray[np.float64],
        timestamps: NDArray[np.float64] | None = None,
    ) -> list[list[can.Message]]:
        """Frames of a block of n samples: ``out[i]`` the SYNC of sample i, then the TPDOs of
        every OPERATIONAL node (``ratios`` [V/V] and ``forces`` [N] are (n, 12), cell order)."""
        self._fire(sample)
        n = sample.size
        strain = strain_from_ratio(ratios, self.gauge_factor, self.poisson, bridge=self.bridge)
        si = {"ratio": ratios, "strain": strain, "force": forces}
        ts = np.zeros(n) if timestamps is None else timestamps
        out = [
            [can.Message(timestamp=float(t), arbitration_id=self.sync_id, is_extended_id=False)]
            for t in ts
        ]
        for name, node in self.nodes.items():
            values = {
                signal: (si[inp.quantity][:, i] - inp.offset) / inp.gain
                for signal, i, inp in self.cells.get(name, [])
            }
            missed = self._missed(name, sample)
            for tpdo in node.frames(values, n, timestamps):
                for i in np.flatnonzero(~missed):
                    out[i].append(tpdo[i])
        return out

    def close(self) -> None:
        """Every node's heartbeat stopped and bus shut down (idempotent)."""
        for node in self.nodes.values():
            node.close()


def _pattern_values(spec: CanopenNode) -> Callable[[int], Mapping[str, float]]:
    entries = [e for t in spec.tpdos for e in t.entries]

    def values(n: int) -> dict[str, float]:
        return {e.name: pattern(spec.node_id, e.subindex, n) * e.factor for e in entries}

    return values


def main(argv: Sequence[str] | None = None) -> int:
    """Serve the CANopen nodes of a rig file on its bus (or ``--interface``/``--channel``)
    with :func:`pattern` values, in real time, for ``--seconds`` or until SIGTERM (a separate
    process for the tests on vcan0). Prints ``serving NODE, ...`` once the nodes are up, and
    each node's NMT state and SYNC count at the end."""
    p = argparse.ArgumentParser(prog="python -m rigdaq.sim.canopen_node", description=main.__doc__)
    p.add_argument("rig", help="rig file with CANopen nodes, e.g. rigs/amp-canopen.yaml")
    p.add_argument("--interface", help="python-can interface (default: the rig file's)")
    p.add_argument("--channel", help="channel, e.g. vcan0 (default: the rig file's)")
    p.add_argument("--seconds", type=float, default=30.0, help="serve this long [s]")
    args = p.parse_args(argv)
    from rigdaq.config import load_rig

    cfg = on_channel(load_rig(args.rig).can, args.interface or None, args.channel or None)
    nodes: list[SimulatedNode] = []
    try:
        for b in cfg.buses:
            for spec in b.canopen:
                nodes.append(SimulatedNode(spec, open_bus(b)))
                nodes[-1].serve(_pattern_values(spec))
        stop = threading.Event()
        previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
        print(f"serving {', '.join(n.spec.name for n in nodes)}", flush=True)
        stop.wait(args.seconds)
        signal.signal(signal.SIGTERM, previous)
        for node in nodes:
            print(f"{node.spec.name} {node.state} after {node.syncs} SYNC", flush=True)
    finally:
        for node in nodes:
            node.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
