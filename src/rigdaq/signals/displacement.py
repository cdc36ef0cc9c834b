"""Sinusoid blocks: signals 1, 2 and modified 1, the constant-amplitude sines and the shakedown.

Kat (2012), Ch 2 section 2.1 (digest section 3): signals 1 and 2 are 0.25 Hz sinusoids in
blocks of different static load (offset) and amplitude whose loops nest inside an outer loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import SignalError
from rigdaq.signals.ramps import require_sample_rate, smooth_steps, time_grid

__all__ = ["Block", "block_knots", "sine_blocks"]


class Block(NamedTuple):
    """One block of a block signal: ``cycles`` periods of ``offset + amplitude sin``."""

    offset: float
    amplitude: float
    cycles: float


def block_knots(
    blocks: Sequence[Block], frequency: float, taper: float, transition: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Knot times, offsets and amplitudes of a block signal (for :func:`smooth_steps`).

    The history is: a taper from rest to block 1, each block held for its cycles, a
    ``transition`` between blocks, and a taper from the last block back to rest.
    """
    times = [0.0]
    offsets = [0.0]
    amplitudes = [0.0]
    now = taper
    for i, block in enumerate(blocks):
        if i > 0:
            now += transition
        times += [now, now + block.cycles / frequency]
        offsets += [block.offset, block.offset]
        amplitudes += [block.amplitude, block.amplitude]
        now += block.cycles / frequency
    times.append(now + taper)
    offsets.append(0.0)
    amplitudes.append(0.0)
    return np.array(times), np.array(offsets), np.array(amplitudes)


def sine_blocks(
    blocks: Sequence[Block],
    frequency: float,
    sample_rate: float,
    *,
    taper: float,
    transition: float,
    phase: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sinusoid blocks of given offset and amplitude, tapered from and to rest.

    Parameters
    ----------
    blocks : sequence of Block
        Offset, amplitude (same unit as the result, m or N) and number of cycles of each block.
    frequency : float
        Frequency of the sinusoid [Hz] (0.25 Hz for signals 1 and 2).
    sample_rate : float
        Samples per second [Hz].
    taper : float
        Length of the raised-cosine ramp from rest to the first block and from the last block
        back to rest [s]. Zero only for a single whole-cycle block that starts at rest itself
        (the shakedown sine: offset + amplitude sin(phase) = 0 and cos(phase) = 0).
    transition : float
        Length of the raised-cosine ramp between consecutive blocks [s]; positive when there
        are several blocks.
    phase : float
        Phase of the sinusoid at t = 0 [rad].

    Returns
    -------
    t, y : ndarray
        Sample times [s] and values.

    Notes
    -----
    y(t) = o(t) + a(t) sin(2 pi f t + phase), where o and a are :func:`smooth_steps` histories
    through the block levels with the same ramp shape s(t). During a ramp between levels i and j,
    y = (1 - s)(o_i + a_i sin) + s(o_j + a_j sin), a weighted mean of two block sinusoids, so a
    ramp never leaves the range spanned by the blocks it joins (and a taper never leaves the
    range between rest and the block). With taper and transition a whole number of periods,
    every block starts at the same phase.

    Examples
    --------
    >>> t, y = sine_blocks([Block(-1.0, 1.0, 1)], 1.0, 8.0, taper=1.0, transition=0.0)
    >>> float(y[0]), float(y[-1]), bool(y.max() <= 0.0)
    (0.0, 0.0, True)
    """
    rate = require_sample_rate(sample_rate, frequency)
    _check_blocks(blocks, frequency, taper, transition, phase)
    knot_t, knot_o, knot_a = block_knots(blocks, frequency, taper, transition)
    t = time_grid(float(knot_t[-1]), rate)
    offset = smooth_steps(t, knot_t, knot_o)
    amplitude = smooth_steps(t, knot_t, knot_a)
    return t, offset + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


def _check_blocks(
    blocks: Sequence[Block], frequency: float, taper: float, transition: float, phase: float
) -> None:
    if not blocks:
        raise SignalError("a block signal needs at least one block")
    if not (math.isfinite(frequency) and frequency > 0.0):
        raise SignalError(f"frequency must be a positive number of Hz, got {frequency!r}")
    for block in blocks:
        if not block.cycles > 0.0 or block.amplitude < 0.0:
            raise SignalError(f"block {block} needs positive cycles and a non-negative amplitude")
    if taper < 0.0 or transition < 0.0:
        raise SignalError("taper and transition lengths must not be negative")
    if len(blocks) > 1 and transition == 0.0:
        raise SignalError("blocks must be joined by a transition of positive length")
    if taper == 0.0:
        _check_starts_at_rest(blocks, phase)


def _check_starts_at_rest(blocks: Sequence[Block], phase: float) -> None:
    block = blocks[0]
    scale = max(abs(block.offset), block.amplitude, 1.0)
    at_rest = (
        len(blocks) == 1
        and float(block.cycles).is_integer()
        and abs(block.offset + block.amplitude * math.sin(phase)) <= 1e-12 * scale
        and abs(math.cos(phase)) <= 1e-12
    )
    if not at_rest:
        raise SignalError(
            "a signal without a taper must be one block of whole cycles whose sinusoid starts"
            " at rest (offset + amplitude sin(phase) = 0, cos(phase) = 0); give it a taper"
        )
