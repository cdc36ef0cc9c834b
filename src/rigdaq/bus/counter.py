"""Wrapping sample counters unwrapped into monotonic sample numbers, never by arrival.

Every device frame of one tick of the shared sample clock carries the same wrapping counter
(12 bits in the rigdaq frames; each message may have a width of its own).
:func:`unwrap_counter` unwraps one message's counters; :class:`Counters` keeps, for the messages
of one sample clock, where each one's counter was last, so that each block of frames continues
from it and a message's first frame is placed beside the others' (:mod:`rigdaq.bus.align` groups
the frames of one sample by these numbers).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Anchor", "Counters", "unwrap_counter", "unwrap_seq"]


def _nearest(delta: NDArray[np.int64], hint: NDArray[np.int64], modulus: int) -> NDArray[np.int64]:
    """The value congruent to ``delta`` modulo ``modulus`` nearest to ``hint``."""
    half = modulus // 2
    return hint + ((delta - hint + half) % modulus) - half


def unwrap_counter(
    counter: ArrayLike,
    bits: int,
    start: int | None = None,
    *,
    timestamp: ArrayLike | None = None,
    start_time: float | None = None,
    sample_rate: float | None = None,
) -> NDArray[np.int64]:
    """Unwrap a wrapping ``bits``-bit counter into monotonic sample numbers.

    Parameters
    ----------
    counter : array_like
        Raw counter values, in arrival order.
    bits : int
        Counter width (12 for the rigdaq frames).
    start : int, optional
        Sample number of the previous frame (or of the group); the first value is unwrapped
        relative to it. Without it the first value is its own sample number.
    timestamp, start_time, sample_rate : optional
        Arrival times [s], the arrival time of ``start`` and the sample rate [Hz]. Given, each
        step is taken as the one congruent to the counter step nearest to the elapsed time,
        so gaps longer than half the counter period unwrap correctly.

    Notes
    -----
    With modulus M = 2^bits, step_i = h_i + ((c_i - c_(i-1) - h_i + M/2) mod M) - M/2, where
    h_i is the step the arrival times suggest (0 without them). Reordered frames give negative
    steps and are placed where they belong; the result is exact while arrival jitter stays
    under M/2 samples (4.1 s for 12 bits at 500 Hz).

    Examples
    --------
    >>> unwrap_counter([4094, 4095, 0, 2, 1], 12).tolist()
    [4094, 4095, 4096, 4098, 4097]
    """
    t = None if timestamp is None else np.asarray(timestamp, dtype=np.float64)
    return unwrap_seq(np.asarray(counter, dtype=np.int64), bits, start, t, start_time, sample_rate)[
        0
    ]


def unwrap_seq(
    c: NDArray[np.int64],
    bits: int,
    start: int | None,
    t: NDArray[np.float64] | None,
    start_time: float | None,
    sample_rate: float | None,
) -> tuple[NDArray[np.int64], bool]:
    """:func:`unwrap_counter`, and whether the samples are consecutive (each one step on)."""
    if c.size == 0:
        return c, True
    m = 1 << bits
    t = t if sample_rate else None
    first = _first_sample(int(c[0]), m, start, t, start_time, sample_rate)
    if c.size == 1:
        return np.array([first], np.int64), True
    d = c[1:] - c[:-1]
    if bool(np.all((d == 1) | (d == 1 - m))):  # the normal case: consecutive samples
        return first + np.arange(c.size, dtype=np.int64), True
    hint = np.zeros(c.size - 1, np.int64)
    if t is not None and sample_rate:
        hint = np.rint((t[1:] - t[:-1]) * sample_rate).astype(np.int64)
    steps = _nearest(d, hint, m)
    out = np.empty_like(c)
    out[0] = first
    np.cumsum(steps, out=out[1:])
    out[1:] += first
    return out, False


def _first_sample(
    c0: int,
    m: int,
    start: int | None,
    t: NDArray[np.float64] | None,
    start_time: float | None,
    sample_rate: float | None,
) -> int:
    if start is None:
        return c0
    hint = 0
    if t is not None and start_time is not None and sample_rate:
        hint = round((float(t[0]) - start_time) * sample_rate)
    half = m // 2
    return start + hint + ((c0 - start - hint + half) % m) - half


@dataclass
class Anchor:
    """A sample number and the arrival time [s] of its frame."""

    sample: int
    time: float


class Counters:
    """The unwrapped counters of the messages of one sample clock (message ``k``: index ``k``).

    ``bits`` is each message's counter width; ``sample_rate`` [Hz], given, lets gaps longer
    than half a counter period unwrap by the arrival times. ``ref`` is the newest sample seen.
    """

    def __init__(self, bits: Sequence[int], sample_rate: float | None = None) -> None:
        self.bits = tuple(int(b) for b in bits)
        self.sample_rate = sample_rate
        self._last: list[Anchor | None] = [None] * len(self.bits)
        self.ref: Anchor | None = None

    def unwrap(
        self, k: int, counter: NDArray[np.int64], t: NDArray, first: Anchor | None
    ) -> tuple[NDArray, bool]:
        """Message ``k``'s counters as sample numbers (and whether they are consecutive), each
        block continuing from its last; ``first`` is the first frame of the other messages of
        this block."""
        # a member's first frame is placed beside the first frame of this push (interleaved
        # with it), not beside the newest sample seen: a narrow counter may wrap in between
        anchor = self._last[k] or first or self.ref
        start = None if anchor is None else anchor.sample
        t0 = None if anchor is None else anchor.time
        seq, consecutive = unwrap_seq(counter, self.bits[k], start, t, t0, self.sample_rate)
        if seq.size:
            self._last[k] = Anchor(int(seq[-1]), float(t[-1]))
            i = seq.size - 1 if consecutive else int(np.argmax(seq))
            if self.ref is None or seq[i] > self.ref.sample:
                self.ref = Anchor(int(seq[i]), float(t[i]))
        return seq, consecutive
