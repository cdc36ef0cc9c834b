"""Alignment of device frames into samples by their wrapping sample counter, never by arrival.

Every device frame of one tick of the shared sample clock carries the same wrapping counter
(12 bits in ``rigs/rigdaq.dbc``; each message may have its own width). :class:`Aligner` unwraps
each message's counter into a monotonic sample number (:mod:`rigdaq.bus.counter`), groups frames
of the same sample, and emits samples in order once complete, or once older than a horizon.
The first sample is held for one horizon: a reordered frame of an earlier sample may still
arrive, and emitting first would make it late (lost).

Rule for incomplete samples (documented in docs/bus.md): a sample of which some but not all
frames arrived within the horizon is emitted NaN-filled in the missing columns with
``complete = False``; a sample of which no frame arrived is not emitted (its sample number is
simply absent). Both are counted in the link-health record, per message, so loss is never
hidden and the time base (sample number / sample rate) stays exact. One exception: a first
sample that is incomplete where the next one is complete is the sample rigdaq joined mid-way
(a rig already sending when the socket opened); it is left out and its frames are counted in
``rejected_frames`` with :data:`REASON_JOINED`, not as lost.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.bus.counter import Anchor, Counters
from rigdaq.bus.health import LinkHealth

__all__ = ["REASON_JOINED", "Aligner", "Member", "SampleBlock"]

#: why the frames of a first sample cut by joining a running bus are left out
REASON_JOINED = "before the first complete sample (joined mid-sample)"


def _as_slice(rows: NDArray[np.intp]) -> slice | NDArray[np.intp]:
    """``rows`` as a slice when they are distinct and consecutive (copy instead of scatter)."""
    if rows.size and rows[-1] - rows[0] == rows.size - 1 and bool(np.all(rows[1:] > rows[:-1])):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _group(seq: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.intp]]:
    """Sorted distinct values and the inverse index, like ``np.unique``; O(n) when dense."""
    if seq.size == 0:
        return seq, np.empty(0, np.intp)
    lo = int(seq.min())
    span = int(seq.max()) - lo + 1
    if span > 4 * seq.size + 64:
        uniq, inv = np.unique(seq, return_inverse=True)
        return uniq, inv.reshape(-1)
    off = seq - lo
    mask = np.zeros(span, bool)
    mask[off] = True
    return lo + np.flatnonzero(mask), (np.cumsum(mask) - 1)[off]


def _final(
    uniq: NDArray[np.int64], complete: NDArray[np.bool_], old: int, emitted: int | None
) -> int:
    """How many of the pending samples ``uniq`` are final: the leading ones that are complete
    or at most sample ``old`` (a horizon behind the newest), with no gap before them younger
    than that (frames of the missing samples may still come; at start-up, none before the
    first sample either, as an earlier first frame may still arrive)."""
    prev = np.empty_like(uniq)
    prev[1:] = uniq[:-1]
    prev[:1] = uniq[:1] - 1 if emitted is None else emitted
    young_gap = (uniq - prev > 1) & (prev + 1 > old)
    if emitted is None:  # start-up: an earlier first frame may still arrive
        young_gap[:1] = uniq[:1] > old
    final = (complete | (uniq <= old)) & ~young_gap
    return int(np.argmin(final)) if not final.all() else uniq.size


@dataclass(frozen=True)
class Member:
    """One message taking part in alignment: its key and the output column of each signal.

    ``columns`` maps a decoded signal name to the name of its output column.
    """

    key: str
    columns: Mapping[str, str]


@dataclass(frozen=True)
class SampleBlock:
    """Aligned samples in sample-number order.

    ``sample`` is the unwrapped sample number (time = sample / sample_rate, up to the origin),
    ``counter`` the sample number wrapped to the narrowest counter width, ``arrival`` the
    arrival time of the sample's latest frame [s], ``complete`` whether every member's frame
    arrived; ``values`` maps column name to a float64 array, NaN where its frame is missing.
    """

    sample: NDArray[np.int64]
    counter: NDArray[np.int64]
    arrival: NDArray[np.float64]
    complete: NDArray[np.bool_]
    values: dict[str, NDArray[np.float64]] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.sample.shape[0])

    def __getitem__(self, column: str) -> NDArray[np.float64]:
        return self.values[column]

    def take(self, index: NDArray[np.intp] | NDArray[np.bool_] | slice) -> SampleBlock:
        """The samples selected by an index, mask or slice, in that order."""
        return SampleBlock(
            self.sample[index],
            self.counter[index],
            self.arrival[index],
            self.complete[index],
            {c: v[index] for c, v in self.values.items()},
        )

    @classmethod
    def concatenate(cls, blocks: Sequence[SampleBlock], columns: Sequence[str]) -> SampleBlock:
        """Join blocks in order."""
        if not blocks:
            e = np.empty(0)
            return cls(
                e.astype(np.int64), e.astype(np.int64), e, e.astype(bool), {c: e for c in columns}
            )
        return cls(
            np.concatenate([b.sample for b in blocks]),
            np.concatenate([b.counter for b in blocks]),
            np.concatenate([b.arrival for b in blocks]),
            np.concatenate([b.complete for b in blocks]),
            {c: np.concatenate([b.values[c] for b in blocks]) for c in columns},
        )


# member, sample numbers, arrival times, values (member columns x frames), consecutive
_Part = tuple[int, NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], bool]
_Frames = tuple[ArrayLike, ArrayLike, Mapping[str, ArrayLike]]
_Arrays = tuple[ArrayLike, ArrayLike, NDArray[np.float64]]


class Aligner:
    """Groups frames of one sample by counter across messages (and buses) of one sample clock.

    Parameters
    ----------
    members : sequence of Member
        The messages that make up one sample.
    counter_bits : int or sequence of int
        Width of the wrapping counter: one for all members, or one per member (each device
        message may carry a counter of its own width).
    horizon : int
        Samples to wait for a missing frame: a sample is emitted incomplete once the newest
        sample seen is ``horizon`` ahead of it. Complete samples are emitted at once.
    sample_rate : float, optional
        [Hz]; with arrival times it lets gaps longer than half the counter period unwrap.
    health : LinkHealth, optional
        Where losses are counted (a new record if not given).

    Notes
    -----
    The normal case of a healthy bus, where each member's frames of a block are consecutive
    samples that (with the pending ones) cover one range without a gap and none is late, is
    filled by slices; anything else takes the general path (grouping and scatters). Both give
    the same samples and counts.
    """

    def __init__(
        self,
        members: Sequence[Member],
        *,
        counter_bits: int | Sequence[int] = 12,
        horizon: int = 64,
        sample_rate: float | None = None,
        health: LinkHealth | None = None,
    ) -> None:
        if not members:
            raise ValueError("Aligner needs at least one member message")
        bits = [counter_bits] * len(members) if isinstance(counter_bits, int) else counter_bits
        if len(bits) != len(members):
            raise ValueError(f"{len(bits)} counter widths for {len(members)} members")
        if not 0 < horizon < (1 << min(bits)) // 2:
            raise ValueError(f"horizon must be in (0, {(1 << min(bits)) // 2}), got {horizon}")
        self.members = tuple(members)
        self.member_bits = tuple(int(b) for b in bits)
        self.bits = min(self.member_bits)
        self.horizon = horizon
        self.sample_rate = sample_rate
        self.health = health if health is not None else LinkHealth()
        self.columns: tuple[str, ...] = tuple(c for m in self.members for c in m.columns.values())
        self._index = {m.key: i for i, m in enumerate(self.members)}
        self._cols = [
            np.array([self.columns.index(c) for c in m.columns.values()], np.intp)
            for m in self.members
        ]
        # each member's rows of the value matrix: a slice where its columns are distinct names
        self._rows = [
            slice(int(c[0]), int(c[-1]) + 1)
            if c.size and bool(np.all(c == c[0] + np.arange(c.size)))
            else None
            for c in self._cols
        ]
        self._counters = Counters(self.member_bits, sample_rate)
        self._emitted: int | None = None
        self._pend_sample = np.empty(0, np.int64)
        # column-major: one contiguous row per column / member, for cheap 1-D scatters
        self._pend_vals = np.empty((len(self.columns), 0))
        self._pend_present = np.empty((len(self.members), 0), bool)
        self._pend_arrival = np.empty(0)

    def push(self, frames: Mapping[str, _Frames], *, flush: bool = False) -> SampleBlock:
        """Add decoded frames and return the samples now final.

        Parameters
        ----------
        frames : mapping
            Member key -> (counter, arrival time, {signal: values}), arrays in arrival order.
        flush : bool
            Emit every pending sample, complete or not (end of acquisition).
        """
        arrays: dict[str, _Arrays] = {}
        for key, (counter, t, signals) in frames.items():
            c = np.asarray(counter, dtype=np.int64)
            values = np.empty((len(self._cols[self._index[key]]), c.size))
            for row, sig in zip(values, self.members[self._index[key]].columns, strict=True):
                row[...] = signals[sig]
            arrays[key] = (c, t, values)
        return self.push_arrays(arrays, flush=flush)

    def push_arrays(self, frames: Mapping[str, _Arrays], *, flush: bool = False) -> SampleBlock:
        """:meth:`push` with each member's values as one (columns, frames) float64 array.

        Parameters
        ----------
        frames : mapping
            Member key -> (counter, arrival time, values); row i of values is the signal of
            ``member.columns``' i-th entry.
        flush : bool
            Emit every pending sample, complete or not (end of acquisition).
        """
        parts: list[_Part] = []
        first: Anchor | None = None
        # the widest counters first: a narrower one is unwrapped against them
        order = sorted(frames, key=lambda key: -self.member_bits[self._index[key]])
        for key in order:
            counter, t, values = frames[key]
            k = self._index[key]
            c = np.asarray(counter, dtype=np.int64)
            tt = np.asarray(t, dtype=np.float64)
            if tt.shape != c.shape:
                tt = np.broadcast_to(tt, c.shape)
            seq, consecutive = self._counters.unwrap(k, c, tt, first)
            if seq.size:
                parts.append((k, seq, tt, values, consecutive))
                if first is None:
                    first = Anchor(int(seq[0]), float(tt[0]))
        span = self._span(parts)
        return self._merge_span(parts, *span, flush) if span else self._merge(parts, flush)

    def _span(self, parts: list[_Part]) -> tuple[int, int] | None:
        """(first, last) sample when the fast path applies (see Notes), else None."""
        if not parts or not all(p[4] for p in parts):
            return None
        spans = [(int(seq[0]), int(seq[-1])) for _, seq, _, _, _ in parts]
        if self._emitted is not None and min(spans)[0] <= self._emitted:
            return None  # late frames
        pend = self._pend_sample
        if pend.size:
            lo, hi = int(pend[0]), int(pend[-1])
            if hi - lo + 1 != pend.size:
                return None
            spans.append((lo, hi))
        spans.sort()
        lo, hi = spans[0]
        for a, b in spans[1:]:
            if a > hi + 1:
                return None  # a gap: samples of which no frame arrived
            hi = max(hi, b)
        return lo, hi

    def _new(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
        """Empty values, presence and arrival for ``n`` samples, pending ones not yet in."""
        vals = np.full((len(self.columns), n), np.nan)
        return vals, np.zeros((len(self.members), n), bool), np.full(n, -np.inf)

    def _merge_span(self, parts: list[_Part], lo: int, hi: int, flush: bool) -> SampleBlock:
        vals, present, arrival = self._new(hi - lo + 1)
        m = self._pend_sample.size
        if m:
            p = slice(int(self._pend_sample[0]) - lo, int(self._pend_sample[0]) - lo + m)
            vals[:, p], present[:, p], arrival[p] = (
                self._pend_vals,
                self._pend_present,
                self._pend_arrival,
            )
        for k, seq, t, values, _ in parts:
            rows = slice(int(seq[0]) - lo, int(seq[0]) - lo + seq.size)
            mine = present[k, rows]
            self.health.count("duplicate_frames", self.members[k].key, int(np.count_nonzero(mine)))
            mine[...] = True
            self._put(k, vals, rows, values)
            np.maximum(arrival[rows], t, out=arrival[rows])
        return self._emit(np.arange(lo, hi + 1, dtype=np.int64), vals, present, arrival, flush)

    def _put(
        self,
        k: int,
        vals: NDArray[np.float64],
        where: slice | NDArray[np.intp],
        values: NDArray[np.float64],
    ) -> None:
        """Write member ``k``'s values into its columns of the samples ``where``."""
        rows = self._rows[k]
        if rows is not None:
            vals[rows, where] = values
        else:  # a column name shared with another member: column by column, as named
            for col, v in zip(self._cols[k], values, strict=True):
                vals[col, where] = v

    def _drop_late(self, k: int, seq: NDArray[np.int64]) -> NDArray[np.bool_]:
        if self._emitted is None:
            return np.ones(seq.shape, bool)
        keep = seq > self._emitted
        self.health.count("late_frames", self.members[k].key, int((~keep).sum()))
        return keep

    def _merge(self, parts: list[_Part], flush: bool) -> SampleBlock:
        keeps = [self._drop_late(k, seq) for k, seq, _, _, _ in parts]
        new_seq = [p[1][keep] for p, keep in zip(parts, keeps, strict=True)]
        m = self._pend_sample.size
        uniq, inv = _group(np.concatenate([self._pend_sample, *new_seq]))
        vals, present, arrival = self._new(uniq.size)
        if m:
            vals[:, inv[:m]] = self._pend_vals
            present[:, inv[:m]] = self._pend_present
            arrival[inv[:m]] = self._pend_arrival
        pos = m
        for (k, _, t, values, _), keep, seq in zip(parts, keeps, new_seq, strict=True):
            rows = inv[pos : pos + seq.size]
            pos += seq.size
            self._fill(k, rows, t[keep], values, keep, vals, present, arrival)
        return self._emit(uniq, vals, present, arrival, flush)

    def _fill(
        self,
        k: int,
        rows: NDArray[np.intp],
        t: NDArray[np.float64],
        values: NDArray[np.float64],
        keep: NDArray[np.bool_],
        vals: NDArray[np.float64],
        present: NDArray[np.bool_],
        arrival: NDArray[np.float64],
    ) -> None:
        mine = present[k]
        before = int(np.count_nonzero(mine))
        mine[rows] = True
        dup = rows.size - (int(np.count_nonzero(mine)) - before)
        self.health.count("duplicate_frames", self.members[k].key, dup)
        where = _as_slice(rows) if dup == 0 else rows
        self._put(k, vals, where, values if bool(keep.all()) else values[:, keep])
        arrival[where] = np.maximum(arrival[where], t)

    def _emit(
        self,
        uniq: NDArray[np.int64],
        vals: NDArray[np.float64],
        present: NDArray[np.bool_],
        arrival: NDArray[np.float64],
        flush: bool,
    ) -> SampleBlock:
        complete: NDArray[np.bool_] = np.all(present, axis=0)
        ref = self._counters.ref
        if flush or ref is None:
            n = uniq.size
        else:
            n = _final(uniq, complete, ref.sample - self.horizon, self._emitted)
        joined = self._emitted is None and n > 1 and not complete[0] and complete[1]
        if joined and uniq[1] == uniq[0] + 1:  # a running bus joined mid-sample: not a loss
            self._cut_first(present[:, 0])
            uniq, vals, present = uniq[1:], vals[:, 1:], present[:, 1:]
            arrival, complete, n = arrival[1:], complete[1:], n - 1
        self._pend_sample, self._pend_vals = uniq[n:], vals[:, n:]
        self._pend_present, self._pend_arrival = present[:, n:], arrival[n:]
        out_seq = uniq[:n]
        self._account(out_seq, present[:, :n], complete[:n])
        return SampleBlock(
            sample=out_seq,
            counter=out_seq & ((1 << self.bits) - 1),
            arrival=arrival[:n],
            complete=complete[:n],
            values={c: vals[i, :n] for i, c in enumerate(self.columns)},
        )

    def _cut_first(self, present: NDArray[np.bool_]) -> None:
        """The first sample, incomplete where the next is complete, is one that rigdaq joined
        mid-way (its other frames went out before the socket was open): left out, its frames
        counted in ``rejected_frames``, not as lost."""
        for mem, here in zip(self.members, present.tolist(), strict=True):
            if here:
                self.health.count("rejected_frames", f"{mem.key}: {REASON_JOINED}", 1)

    def _account(self, seq: NDArray[np.int64], present: NDArray, complete: NDArray) -> None:
        if seq.size == 0:
            return
        h = self.health
        prev = seq[0] - 1 if self._emitted is None else self._emitted
        lost = int(seq[-1] - prev - seq.size)
        self._emitted = int(seq[-1])
        n_complete = int(np.count_nonzero(complete))
        h.samples_complete += n_complete
        h.samples_incomplete += seq.size - n_complete
        h.samples_lost += lost
        have = np.count_nonzero(present, axis=1).tolist()
        for mem, n in zip(self.members, have, strict=True):
            h.count("missing_frames", mem.key, seq.size - n + lost)

    def flush(self) -> SampleBlock:
        """Emit every pending sample (end of acquisition)."""
        return self._merge([], flush=True)
