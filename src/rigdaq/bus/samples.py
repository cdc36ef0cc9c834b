"""Frames of every bus to aligned samples: DBC block decoding, health counting, alignment.

:class:`SampleDecoder` is the whole receive-side processing that does not touch a bus, so the
same code serves the live acquisition and the re-processing of recorded frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rigdaq.bus.align import Aligner, Member, SampleBlock
from rigdaq.bus.codec import BlockDecoder, FrameBlock, MessageLayout
from rigdaq.bus.health import LinkHealth
from rigdaq.config.can import CanConfig
from rigdaq.errors import ConfigError

__all__ = ["COUNTER_SIGNAL", "FLAG_PREFIXES", "SampleDecoder"]

#: Name of the sample-counter signal every aligned message must carry.
COUNTER_SIGNAL = "counter"
#: Signals whose set bit is counted in ``LinkHealth.flags`` (amplifier overload, sensor fault).
FLAG_PREFIXES = ("overload", "fault")


_Frames = tuple[ArrayLike, ArrayLike, Mapping[str, ArrayLike]]


@dataclass(frozen=True)
class _Source:
    key: str
    bus: str
    layout: MessageLayout
    member: Member
    flags: tuple[str, ...]


def _columns(config: CanConfig, bus: str, layout: MessageLayout) -> dict[str, str]:
    mapped = {c.signal: c.name for c in config.channels if (c.bus, c.message) == (bus, layout.name)}
    for sig in layout.signals:
        if sig.name not in mapped and sig.name != COUNTER_SIGNAL:
            mapped[sig.name] = f"{layout.name}.{sig.name}"
    return mapped


class SampleDecoder:
    """Decode blocks of frames of every bus of a CAN section into aligned samples.

    Output columns: each configured channel under its own name (``L4``, ``displacement``), and
    every other signal of the messages involved (status bits) as ``MESSAGE.signal``.

    Parameters
    ----------
    config : CanConfig
        Buses (with their DBC) and the channel map.
    horizon : int
        Samples to wait for a late frame before emitting a sample incomplete.
    health : LinkHealth, optional
        Where counts go (a new record by default).
    arrival_hints : bool
        Use arrival times to unwrap gaps longer than half the counter period (right for
        devices on a real sample clock). Off for a stepped virtual rig on a real bus, whose
        frames arrive at the machine's pace, not the sample clock's.

    Raises
    ------
    ConfigError
        A channel names an unknown message or signal, a message has no ``counter`` signal, or
        the counters differ in width.
    """

    def __init__(
        self,
        config: CanConfig,
        *,
        horizon: int = 64,
        health: LinkHealth | None = None,
        arrival_hints: bool = True,
    ) -> None:
        self.config = config
        self.health = (
            health if health is not None else LinkHealth(tuple(b.name for b in config.buses))
        )
        self.decoders = {b.name: BlockDecoder(b.dbc) for b in config.buses}
        self.sources = self._sources()
        widths = {s.layout.signal(COUNTER_SIGNAL).length for s in self.sources.values()}
        if len(widths) > 1:
            raise ConfigError("DBC", COUNTER_SIGNAL, sorted(widths), "one counter width")
        self.aligner = Aligner(
            [s.member for s in self.sources.values()],
            counter_bits=widths.pop(),
            horizon=horizon,
            sample_rate=config.sample_rate if arrival_hints else None,
            health=self.health,
        )
        self.columns = self.aligner.columns
        shapes: dict[tuple[object, ...], int] = {}
        self._layout_group = {
            src.key: shapes.setdefault(
                (src.bus, src.layout.length, *src.layout.signals), len(shapes)
            )
            for src in self.sources.values()
        }
        if len(set(self.columns)) != len(self.columns):
            raise ConfigError("rig", "can.channels", list(self.columns), "unique column names")

    def _layout(self, bus: str, message: str, signal: str) -> MessageLayout:
        try:
            layout = self.decoders[bus].message(message)
            layout.signal(signal)
        except KeyError as exc:
            raise ConfigError(self.config.bus(bus).dbc, message, signal, str(exc)) from None
        return layout

    def _sources(self) -> dict[tuple[str, str], _Source]:
        out: dict[tuple[str, str], _Source] = {}
        for ch in self.config.channels:
            layout = self._layout(ch.bus, ch.message, ch.signal)
            if (ch.bus, ch.message) in out:
                continue
            self._layout(ch.bus, ch.message, COUNTER_SIGNAL)
            key = f"{ch.bus}/{ch.message}"
            flags = tuple(s.name for s in layout.signals if s.name.startswith(FLAG_PREFIXES))
            member = Member(key, _columns(self.config, ch.bus, layout))
            out[(ch.bus, ch.message)] = _Source(key, ch.bus, layout, member, flags)
        return out

    def process(self, frames: Mapping[str, FrameBlock], *, flush: bool = False) -> SampleBlock:
        """Decode and align one block of frames per bus; returns the samples now final."""
        parts: dict[str, _Frames] = {}
        for bus, block in frames.items():
            parts.update(self._decode_bus(bus, block))
        return self.aligner.push(parts, flush=flush)

    def flush(self) -> SampleBlock:
        """Emit every pending sample, complete or not."""
        return self.aligner.flush()

    def _decode_bus(self, bus: str, block: FrameBlock) -> dict[str, _Frames]:
        dec = self.decoders[bus]
        rows_by_msg = dec.split(block)
        self._count_unknown(block, rows_by_msg)
        # messages of one layout (the six bridge frames) are decoded in one batch
        groups: dict[int, list[tuple[_Source, np.ndarray]]] = {}
        for name, rows in rows_by_msg.items():
            layout = dec.message(name)
            good = rows[block.dlc[rows] == layout.length]
            self.health.count("wrong_dlc", name, rows.size - good.size)
            self.health.count("messages", name, good.size)
            src = self.sources.get((bus, name))
            if src is not None and good.size:
                groups.setdefault(self._layout_group[src.key], []).append((src, good))
        parts: dict[str, _Frames] = {}
        for members in groups.values():
            parts.update(self._decode_group(block, members))
        return parts

    def _decode_group(
        self, block: FrameBlock, members: list[tuple[_Source, np.ndarray]]
    ) -> dict[str, _Frames]:
        first = members[0][0]
        rows = np.concatenate([r for _, r in members]) if len(members) > 1 else members[0][1]
        values = self.decoders[first.bus].decode_rows(first.layout.name, block, rows)
        t = block.timestamp[rows]
        out: dict[str, _Frames] = {}
        start = 0
        for src, r in members:
            part = slice(start, start + r.size)
            start += r.size
            vals = {k: v[part] for k, v in values.items()}
            for f in src.flags:
                n = int(np.count_nonzero(vals[f]))
                self.health.count("flags", f"{src.layout.name}.{f}", n)
            out[src.key] = (vals[COUNTER_SIGNAL], t[part], vals)
        return out

    def _count_unknown(self, block: FrameBlock, rows_by_msg: Mapping[str, np.ndarray]) -> None:
        known = np.zeros(len(block), bool)
        for rows in rows_by_msg.values():
            known[rows] = True
        unknown = ~known & ~block.is_error
        if unknown.any():
            ids, counts = np.unique(block.arbitration_id[unknown], return_counts=True)
            for i, n in zip(ids.tolist(), counts.tolist(), strict=True):
                self.health.count("unknown_ids", i, n)
