"""Signals 1, 2 and modified 1 (Kat (2012) Ch 2 2.1, digest section 3) and the block generator."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from rigdaq.errors import SignalError
from rigdaq.signals import Block, default_library, displacement_signal, make_signal, sine_blocks
from rigdaq.signals.definitions import BlocksSignal

RATE = 50.0


def _blocks(name: str) -> BlocksSignal:
    definition = default_library().get(name)
    assert isinstance(definition, BlocksSignal)
    return definition


@pytest.mark.parametrize("name", ["1", "2", "1m"])
def test_spectral_peak_is_a_quarter_hertz(name: str, spectral_peak: Callable[..., float]) -> None:
    t, x = make_signal(name, RATE)
    assert spectral_peak(t, x) == pytest.approx(0.25, abs=1.0 / t[-1])


@pytest.mark.parametrize("name", ["1", "2", "1m"])
def test_block_signals_start_and_end_at_rest(
    name: str, assert_at_rest: Callable[..., None]
) -> None:
    assert_at_rest(*make_signal(name, RATE))


@pytest.mark.parametrize("name", ["1", "2", "1m"])
def test_every_block_nests_inside_the_outer_loop(name: str) -> None:
    blocks = _blocks(name).blocks
    outer = blocks[0]
    low, high = outer.offset - outer.amplitude, outer.offset + outer.amplitude
    for block in blocks:
        assert low - 1e-12 <= block.offset - block.amplitude
        assert block.offset + block.amplitude <= high + 1e-12
    _, x = make_signal(name, RATE)
    assert x.min() == pytest.approx(low, abs=1e-12)
    assert x.max() == pytest.approx(max(high, 0.0), abs=1e-12)


def test_signals_have_several_offset_amplitude_combinations() -> None:
    for name in ("1", "2", "1m"):
        combos = {(b.offset, b.amplitude) for b in _blocks(name).blocks}
        assert len(combos) >= 5
        assert len({o for o, _ in combos}) >= 3
    assert {(b.offset, b.amplitude) for b in _blocks("1").blocks} != {
        (b.offset, b.amplitude) for b in _blocks("2").blocks
    }


def test_signal_1_reaches_slightly_into_extension() -> None:
    _, x = displacement_signal(1, RATE)
    assert 0.0 < x.max() <= 0.005
    assert x.max() == pytest.approx(0.002, abs=1e-12)


def test_modified_signal_1_never_extends_the_spring() -> None:
    _, x = make_signal("1m", 1000.0)
    assert x.max() <= 0.0


def test_signal_2_stays_in_compression() -> None:
    _, x = displacement_signal(2, RATE)
    assert x.max() <= 0.0


def test_each_block_holds_its_level_for_its_cycles() -> None:
    definition = _blocks("1")
    t, x = make_signal("1", RATE)
    start = definition.taper
    for i, block in enumerate(definition.blocks):
        start += definition.transition if i else 0.0
        inside = (t >= start) & (t <= start + block.cycles / definition.frequency)
        expected = block.offset + block.amplitude * np.sin(2 * np.pi * definition.frequency * t)
        np.testing.assert_allclose(x[inside], expected[inside], rtol=0, atol=1e-12)
        start += block.cycles / definition.frequency


def test_ramps_stay_within_the_blocks_they_join() -> None:
    t, x = sine_blocks(
        [Block(-0.01, 0.005, 1), Block(-0.05, 0.002, 1)], 1.0, 200.0, taper=1.0, transition=3.0
    )
    ramp = (t > 2.0) & (t < 5.0)
    assert x[ramp].min() >= -0.052 - 1e-12
    assert x[ramp].max() <= -0.005 + 1e-12


def test_zero_taper_is_refused_unless_the_sine_starts_at_rest(
    assert_at_rest: Callable[..., None],
) -> None:
    with pytest.raises(SignalError, match="taper"):
        sine_blocks([Block(-1.0, 1.0, 2)], 1.0, 10.0, taper=0.0, transition=0.0)
    t, x = sine_blocks(
        [Block(-1.0, 1.0, 2)], 1.0, 1000.0, taper=0.0, transition=0.0, phase=math.pi / 2
    )
    assert_at_rest(t, x)


def test_several_blocks_need_a_transition() -> None:
    with pytest.raises(SignalError, match="transition"):
        sine_blocks([Block(0, 1, 1), Block(0, 2, 1)], 1.0, 10.0, taper=1.0, transition=0.0)
