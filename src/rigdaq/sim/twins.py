"""Amplifier twins for any DBC: the rig file's channel map, units and framing, simulated.

:class:`MappedAmplifiers` stands in for whatever amplifiers a rig file describes: every cell
channel's DBC message and signal, its unit (a bridge ratio, a strain or a force; digits with a
two-point scale) and its message's framing (a counter of any name and width, frames released by
a SYNC frame, or counter-less frames placed by timestamp). It is what ``--virtual`` runs for a
rig whose cells are not on the default BRIDGE frames, so the same characterisation runs for a
counter-less 4 x int16 big-endian amplifier (``rigs/amp4-time.yaml``), a float32 amplifier
released by SYNC (``rigs/ampf-sync.yaml``) or any other layout. Frames are encoded by
:class:`rigdaq.canmodel.encoder.BlockEncoder` straight from the DBC.

What a twin tells the rig that sends its frames (:class:`rigdaq.sim.rig.VirtualRig`, stepped or
in real time, and ``rigdaq emulate``) is the :class:`AmplifierTwin` protocol: the SYNC frames it
sends itself ahead of each sample (``lead``), the SYNC frames of another node (rigdaq's
``produce_sync``) that release each sample instead (``released_by``), and whether its frames
must leave one sample at a time on its own clock (``paced``: counter-less frames placed by
timestamp). Another kind of device is one more class with these four members.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, cast

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.samples import SampleDecoder
from rigdaq.canmodel.codec import MessageLayout
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.can import CanConfig
from rigdaq.loadcell.bridge import BridgeType, strain_from_ratio
from rigdaq.sim.amplifier import FRONT_MESSAGES, REAR_MESSAGES
from rigdaq.sim.canopen_node import CanopenAmplifiers

if TYPE_CHECKING:
    from rigdaq.config.rig import Rig

__all__ = ["AmplifierTwin", "MappedAmplifiers"]


class AmplifierTwin(Protocol):
    """What the virtual rig needs of an amplifier twin (see the module docstring)."""

    @property
    def lead(self) -> int:
        """Frames at the head of each sample that must precede the others (SYNC frames)."""
        ...

    @property
    def released_by(self) -> frozenset[tuple[int, bool]]:
        """(id, extended) of the SYNC frames of another node, each releasing one sample."""
        ...

    @property
    def paced(self) -> bool:
        """Frames must leave one sample at a time on the sample clock (time framing)."""
        ...

    def frames(
        self,
        sample: NDArray[np.int64],
        ratios: NDArray[np.float64],
        forces: NDArray[np.float64],
        timestamps: NDArray[np.float64] | None = None,
    ) -> list[list[can.Message]]:
        """The frames of each of a block of samples, ``lead`` frames first."""
        ...


@dataclass(frozen=True)
class _Message:
    layout: MessageLayout
    counter: str  # "" for sync and time framing
    cells: tuple[tuple[str, int], ...]  # (signal, index into the rig's cell order)


class MappedAmplifiers:
    """The amplifiers of a rig's CAN section, simulated (see the module docstring).

    Parameters
    ----------
    config : CanConfig
        The rig's CAN section (a cell's unit and scale live in its channel's ``input``).
    cells : sequence of str
        The rig's cells, front X1..Z3 then rear X1..Z3: the columns of the readings.
    gauge_factor, poisson, bridge : float, float, str
        The bridges' wiring, to turn a simulated ratio into the strain a strain-output
        amplifier reports.
    """

    def __init__(
        self,
        config: CanConfig,
        cells: tuple[str, ...],
        gauge_factor: float,
        poisson: float,
        bridge: BridgeType = "full-poisson",
    ) -> None:
        decoder = SampleDecoder(config, arrival_hints=False)
        index = {c: i for i, c in enumerate(cells)}
        self.inputs = {c.name: c.input for c in config.channels}
        self.gauge_factor, self.poisson, self.bridge = gauge_factor, poisson, bridge
        self.messages: list[_Message] = []
        syncs = set()
        for src in decoder.sources.values():
            mine = tuple((s, index[c]) for s, c in src.member.columns.items() if c in index)
            if mine:
                self.messages.append(_Message(src.layout, src.counter, mine))
            if src.mode == "sync":
                syncs.add((src.bus, src.sync))
        self.paced = any(s.mode == "time" for s in decoder.sources.values())
        produced = {
            (b.name, decoder.decoders[b.name].resolve(b.produce_sync).key)
            for b in config.buses
            if b.produce_sync
        }
        self.released_by = frozenset(
            decoder.decoders[bus].resolve(key).ident for bus, key in syncs & produced
        )
        syncs -= produced  # rigdaq sends those: the twin answers them
        self.encoder = {
            m.layout.key: BlockEncoder(config.bus(_bus(decoder, m.layout)).codec().db)
            for m in self.messages
        }
        self.sync = [decoder.decoders[bus].resolve(key) for bus, key in sorted(syncs)]
        self.cells = tuple(cells)

    @property
    def lead(self) -> int:
        """Frames at the head of each sample that must precede the others (the SYNC frames)."""
        return len(self.sync)

    def frames(
        self,
        sample: NDArray[np.int64],
        ratios: NDArray[np.float64],
        forces: NDArray[np.float64],
        timestamps: NDArray[np.float64] | None = None,
    ) -> list[list[can.Message]]:
        """Frames of a block of n samples: ``out[i]`` the frames of sample i, SYNC first.

        ``ratios`` [V/V] (what the bridges give, noise included) and ``forces`` [N] (the cell
        forces, what a force-output amplifier reports) are (n, 12) in the rig's cell order;
        a strain-output amplifier reports the strain of the ratio.
        """
        strain = strain_from_ratio(ratios, self.gauge_factor, self.poisson, bridge=self.bridge)
        si = {"ratio": ratios, "strain": strain, "force": forces}
        per = [_empty_frames(sync, sample.size, timestamps) for sync in self.sync]
        for m in self.messages:
            signals: dict[str, NDArray] = {}
            for signal, i in m.cells:
                inp = self.inputs[self.cells[i]]
                signals[signal] = (si[inp.quantity][:, i] - inp.offset) / inp.gain
            if m.counter:
                signals[m.counter] = sample % (1 << m.layout.signal(m.counter).length)
            enc = self.encoder[m.layout.key]
            per.append(
                enc.encode_frames(m.layout.key, signals, timestamps=timestamps, saturate=True)
            )
        return [list(f) for f in zip(*per, strict=True)]


def _bus(decoder: SampleDecoder, layout: MessageLayout) -> str:
    return next(s.bus for s in decoder.sources.values() if s.layout is layout)


def _empty_frames(
    layout: MessageLayout, n: int, timestamps: NDArray[np.float64] | None
) -> list[can.Message]:
    ts = np.zeros(n) if timestamps is None else timestamps
    return [
        can.Message(
            timestamp=float(t),
            arbitration_id=layout.frame_id,
            is_extended_id=layout.is_extended,
            data=bytes(layout.length),
        )
        for t in ts
    ]


def _default_amplifiers(rig: Rig) -> bool:
    """True where every cell is on the default BRIDGE frames (ch_a/ch_b, V/V, ``counter``)."""
    messages = dict.fromkeys((*FRONT_MESSAGES, *REAR_MESSAGES))
    for c in rig.cells:
        ch = rig.can.channel(c)
        bus = rig.can.bus(ch.bus)
        if ch.message not in messages or ch.signal not in ("ch_a", "ch_b"):
            return False
        if ch.input.quantity != "ratio" or ch.input.gain != 1 or ch.input.offset:
            return False
        if bus.framing(bus.codec().resolve(ch.message).key) != ("counter", "counter"):
            return False
    return True


def amplifier_twin(rig: Rig, config: CanConfig | None = None) -> AmplifierTwin | None:
    """The amplifier twin of a rig file's channel map (any DBC, unit and framing; CANopen
    nodes on ``config``, the rig's CAN section by default), or None where its cells are on the
    default BRIDGE frames (:class:`BridgeAmplifier` serves them)."""
    amp = rig.amplifier
    bridge = cast("BridgeType", amp.bridge)
    cfg = rig.can if config is None else config
    if any(b.canopen for b in cfg.buses):
        return CanopenAmplifiers(cfg, rig.cells, amp.gauge_factor, amp.poisson, bridge)
    if _default_amplifiers(rig):
        return None
    return MappedAmplifiers(rig.can, rig.cells, amp.gauge_factor, amp.poisson, bridge)
