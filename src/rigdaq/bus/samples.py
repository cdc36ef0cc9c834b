"""Frames of every bus to aligned samples: DBC block decoding, health counting, alignment.

:class:`SampleDecoder` is the whole receive-side processing that does not touch a bus, so the
same code serves the live acquisition and the re-processing of recorded frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.align import Aligner, Member, SampleBlock
from rigdaq.bus.health import LinkHealth
from rigdaq.canmodel.codec import BlockDecoder, MessageLayout
from rigdaq.canmodel.frames import Frames
from rigdaq.config.can import DEFAULT_COUNTER, CanConfig
from rigdaq.errors import ConfigError

__all__ = ["COUNTER_SIGNAL", "FLAG_PREFIXES", "SampleDecoder"]

#: Name of the sample-counter signal of an aligned message whose bus names no other.
COUNTER_SIGNAL = DEFAULT_COUNTER
#: Signals whose set bit is counted in ``LinkHealth.flags`` (amplifier overload, sensor fault).
FLAG_PREFIXES = ("overload", "fault")


_Arrays = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]


#: Counter width given to the aligner for sync- and time-framed messages, whose sample numbers
#: are exact (never wrap in practice).
EXACT_BITS = 62
#: Frames a time-framed device must have sent before its clock period is estimated.
_MIN_FIT = 16
#: A frame further than this fraction of a period from the fitted clock is placed but left out
#: of the fit: one frame half a period off (late, or a burst) would otherwise pull it.
_OUTLIER = 0.3


@dataclass(frozen=True)
class _Source:
    key: str
    bus: str
    layout: MessageLayout
    member: Member
    flags: tuple[str, ...]
    counter: str  # the counter signal ("" for the sync and time framings)
    mode: str = "counter"
    sync: str = ""


class _Clock:
    """A counter-less device's frames placed on the sample clock by timestamp.

    Sample n = n0 + rint((t - t0 - a) / p), with the device's period p and offset a fitted by
    least squares to every frame placed so far (nominal 1 / sample rate until ``_MIN_FIT``
    frames; once fitted, a frame more than ``_OUTLIER`` periods off the fit is left out of it):
    the device clock's drift is followed, and a missing or extra frame still shows as a gap or
    a repeat of n.
    """

    def __init__(self, period: float) -> None:
        self.nominal = period
        self.period = period
        self.offset = 0.0
        self.n0: int | None = None
        self.t0 = 0.0
        self._sums = np.zeros(5)  # count, sum k, sum t, sum k^2, sum k t (relative to n0, t0)

    def place(self, t: NDArray[np.float64], origin: float) -> NDArray[np.int64]:
        """Sample numbers of frames at times ``t`` (origin: the time of sample 0)."""
        if self.n0 is None:
            self.n0, self.t0 = round((float(t[0]) - origin) / self.nominal), float(t[0])
        rel = t - self.t0
        k = np.rint((rel - self.offset) / self.period).astype(np.int64)
        kf = k.astype(np.float64)
        fit, kfit = rel, kf
        if self._sums[0] >= _MIN_FIT:
            near = np.abs(rel - self.offset - self.period * kf) <= _OUTLIER * self.period
            fit, kfit = rel[near], kf[near]
        self._sums += (kfit.size, kfit.sum(), fit.sum(), (kfit * kfit).sum(), (kfit * fit).sum())
        n, sk, st, skk, skt = self._sums
        var = skk - sk * sk / n
        if n >= _MIN_FIT and var > 0:
            self.period = (skt - sk * st / n) / var
            self.offset = (st - self.period * sk) / n
        return k + self.n0

    @property
    def drift_ppm(self) -> float:
        """The device clock's period against the nominal one [parts per million]."""
        return (self.period / self.nominal - 1.0) * 1e6


def _columns(mapped: dict[str, str], layout: MessageLayout, counter: str) -> dict[str, str]:
    """The configured channels of ``layout``, then its other signals as ``KEY.signal``
    (neither the counter nor the multiplexer values that select the signal set)."""
    skip = {counter, *(name for name, _ in layout.selector)}
    for sig in layout.signals:
        if sig.name not in mapped and sig.name not in skip:
            mapped[sig.name] = f"{layout.key}.{sig.name}"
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
        A channel names an unknown or undecodable message or signal, or a message lacks its
        counter signal (``counter`` unless the bus's ``framing`` names another) or has one that
        is not a raw integer.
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
        self.decoders: dict[str, BlockDecoder] = {b.name: b.codec() for b in config.buses}
        self.sources = self._sources()
        for src in self.sources.values():
            self.health.add_source(src.key, src.bus, *src.layout.ident)
        self.aligner = Aligner(
            [s.member for s in self.sources.values()],
            counter_bits=[
                s.layout.signal(s.counter).length if s.counter else EXACT_BITS
                for s in self.sources.values()
            ],
            horizon=horizon,
            sample_rate=config.sample_rate if arrival_hints else None,
            health=self.health,
        )
        self.columns = self.aligner.columns
        self._clocks = {
            s.key: _Clock(1.0 / config.sample_rate)
            for s in self.sources.values()
            if s.mode == "time"
        }
        self._origin: float | None = None
        self._syncs = {(s.bus, s.sync): 0 for s in self.sources.values() if s.mode == "sync"}
        self._sync_rows: dict[str, NDArray[np.intp]] = {}
        shapes: dict[tuple[object, ...], int] = {}
        self._layout_group = {
            src.key: shapes.setdefault(
                (src.bus, src.layout.length, src.counter, *src.layout.signals), len(shapes)
            )
            for src in self.sources.values()
        }
        # per group, the signals its members' columns need (layout order); per member, the
        # rows of those in its column order (None: the same order)
        needed: dict[int, set[str]] = {}
        for src in self.sources.values():
            needed.setdefault(self._layout_group[src.key], set()).update(src.member.columns)
        self._group_signals = {
            g: tuple(s.name for s in src.layout.signals if s.name in needed[g])
            for src in self.sources.values()
            for g in [self._layout_group[src.key]]
        }
        self._order: dict[str, NDArray[np.intp] | None] = {}
        for src in self.sources.values():
            sigs = self._group_signals[self._layout_group[src.key]]
            order = np.array([sigs.index(s) for s in src.member.columns], np.intp)
            same = order.size == len(sigs) and bool(np.all(order == np.arange(len(sigs))))
            self._order[src.key] = None if same else order
        if len(set(self.columns)) != len(self.columns):
            raise ConfigError("rig", "can.channels", list(self.columns), "unique column names")

    def _layout(self, bus: str, message: str, signal: str) -> MessageLayout:
        dbc = self.config.bus(bus).dbc
        layout = self.decoders[bus].resolve(message, signal)
        try:
            layout.signal(signal)
        except KeyError as exc:
            raise ConfigError(dbc, layout.key, signal, str(exc)) from None
        return layout

    def _sources(self) -> dict[tuple[str, str], _Source]:
        out: dict[tuple[str, str], _Source] = {}
        mapped: dict[tuple[str, str], dict[str, str]] = {}
        for ch in self.config.channels:
            layout = self._layout(ch.bus, ch.message, ch.signal)
            mapped.setdefault((ch.bus, layout.key), {})[ch.signal] = ch.name
            if (ch.bus, layout.key) in out:
                continue
            bus = self.config.bus(ch.bus)
            mode, arg = bus.framing(layout.key)
            counter = arg if mode == "counter" else ""
            if mode == "counter":
                self._layout(ch.bus, layout.key, counter)
                sig = layout.signal(counter)
                if sig.is_float or not sig.is_integer:
                    raise ConfigError(bus.dbc, f"{layout.key}.{counter}", sig.unit, "a raw integer")
            flags = tuple(s.name for s in layout.signals if s.name.startswith(FLAG_PREFIXES))
            member = Member(f"{ch.bus}/{layout.key}", mapped[(ch.bus, layout.key)])
            sync = arg if mode == "sync" else ""
            out[(ch.bus, layout.key)] = _Source(
                member.key, ch.bus, layout, member, flags, counter, mode, sync
            )
        for src in out.values():
            _columns(mapped[(src.bus, src.layout.key)], src.layout, src.counter)
        kinds = {(s.mode, s.bus if s.mode == "sync" else "", s.sync) for s in out.values()}
        if len(kinds) > 1:
            found = sorted(f"{s.key}: {s.mode} {s.sync or s.counter}".strip() for s in out.values())
            raise ConfigError(
                "rig", "can.buses.*.framing", found, "one framing for every device of the clock"
            )
        return out

    def process(self, frames: Mapping[str, Frames], *, flush: bool = False) -> SampleBlock:
        """Decode and align one block of frames per bus; returns the samples now final."""
        parts: dict[str, _Arrays] = {}
        for bus, block in frames.items():
            parts.update(self._decode_bus(bus, block))
        return self.aligner.push_arrays(parts, flush=flush)

    def flush(self) -> SampleBlock:
        """Emit every pending sample, complete or not."""
        return self.aligner.flush()

    def _decode_bus(self, bus: str, block: Frames) -> dict[str, _Arrays]:
        dec = self.decoders[bus]
        rejected: dict[tuple[str, str], int] = {}
        width = 64 if self.config.bus(bus).fd else 8
        rows_by_msg = dec.split(block, rejected, max_length=width)
        for (key, reason), n in rejected.items():
            self.health.count("rejected_frames", f"{key}: {reason}", n)
        self._count_unknown(dec, block, rows_by_msg, sum(rejected.values()))
        for b, sync in self._syncs:
            if b == bus:
                self._sync_rows[bus] = rows_by_msg.get(sync, np.empty(0, np.intp))
        # messages of one layout (the six bridge frames) are decoded in one batch
        groups: dict[int, list[tuple[_Source, np.ndarray]]] = {}
        every: dict[int, bool] = {}  # per length: every frame of the block has it (the norm)
        for name, rows in rows_by_msg.items():
            layout = dec.layouts[name]
            if layout.length not in every:
                every[layout.length] = bool(np.all(block.dlc == layout.length))
            good = rows if every[layout.length] else rows[block.dlc[rows] == layout.length]
            self.health.count("wrong_dlc", name, rows.size - good.size)
            self.health.count("messages", name, good.size)
            src = self.sources.get((bus, name))
            if src is not None and src.mode == "sync":
                good = self._after_first_sync(src, good)
            if src is not None and good.size:
                groups.setdefault(self._layout_group[src.key], []).append((src, good))
        parts: dict[str, _Arrays] = {}
        for g, members in groups.items():
            parts.update(self._decode_group(block, g, members))
        for b, sync in self._syncs:
            if b == bus:
                self._syncs[(b, sync)] += self._sync_rows[bus].size
        return parts

    def _sync_samples(self, src: _Source, rows: NDArray[np.intp]) -> NDArray[np.int64]:
        """Sample of each frame released by a SYNC: the SYNC frames before it, less one."""
        sync_rows = self._sync_rows[src.bus]
        base = self._syncs[(src.bus, src.sync)]
        return base + np.searchsorted(sync_rows, rows).astype(np.int64) - 1

    def _after_first_sync(self, src: _Source, rows: NDArray[np.intp]) -> NDArray[np.intp]:
        keep = rows[self._sync_samples(src, rows) >= 0]
        self.health.count(
            "rejected_frames", f"{src.layout.key}: before the first SYNC", rows.size - keep.size
        )
        return keep

    def _time_samples(self, src: _Source, t: NDArray[np.float64]) -> NDArray[np.int64]:
        if self._origin is None:
            self._origin = float(t[0])
        clock = self._clocks[src.key]
        samples = clock.place(t, self._origin)
        self.health.set_drift(src.key, clock.drift_ppm)
        return samples

    def _decode_group(
        self, block: Frames, group: int, members: list[tuple[_Source, np.ndarray]]
    ) -> dict[str, _Arrays]:
        first = members[0][0]
        rows = np.concatenate([r for _, r in members]) if len(members) > 1 else members[0][1]
        sigs = self._group_signals[group]
        values = np.empty((len(sigs), rows.size))  # the columns as floats, as the aligner has them
        into = {s: v for s, v in zip(sigs, values, strict=True) if s != first.counter}
        rest = self.decoders[first.bus].decode_rows_into(first.layout.key, block, rows, into)
        t = block.timestamp[rows]
        counter = rest.get(first.counter)
        if counter is not None and first.counter in sigs:  # the counter as a channel too
            values[sigs.index(first.counter)] = counter
        flags = {f: values[sigs.index(f)] for f in first.flags}
        any_flag = any(np.count_nonzero(v) for v in flags.values())
        out: dict[str, _Arrays] = {}
        start = 0
        for src, r in members:
            part = slice(start, start + r.size)
            start += r.size
            for f in src.flags if any_flag else ():
                n = int(np.count_nonzero(flags[f][part]))
                self.health.count("flags", f"{src.layout.key}.{f}", n)
            order = self._order[src.key]
            if src.mode == "sync":
                seq = self._sync_samples(src, r)
            elif src.mode == "time":
                seq = self._time_samples(src, t[part])
            else:
                seq = np.asarray(counter)[part]
            out[src.key] = (
                seq,
                t[part],
                values[:, part] if order is None else values[order, part],
            )
        return out

    def _count_unknown(
        self,
        dec: BlockDecoder,
        block: Frames,
        rows_by_msg: Mapping[str, np.ndarray],
        n_rejected: int,
    ) -> None:
        n_known = sum(r.size for r in rows_by_msg.values()) + n_rejected
        if n_known == len(block) - int(np.count_nonzero(block.is_error)):
            return  # every data frame belongs to a message (the rows are disjoint)
        known = np.zeros(len(block), bool)
        for rows in rows_by_msg.values():
            known[rows] = True
        unknown = ~known & ~block.is_error
        if unknown.any():
            ids = block.id[unknown].tolist()
            ext = block.is_extended[unknown].tolist()
            counts: dict[int, int] = {}
            for ident in zip(ids, ext, strict=True):
                if ident not in dec.compiled.by_id and ident not in dec.compiled.unsupported_ids:
                    counts[ident[0]] = counts.get(ident[0], 0) + 1
            for i, n in counts.items():
                self.health.count("unknown_ids", i, n)
