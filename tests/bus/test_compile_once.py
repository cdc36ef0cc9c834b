"""Each DBC is compiled once per process: the encoders of the virtual rig, the rig's decoder and
every decoder of the same messages share one compile (counted by the compile's cache)."""

from __future__ import annotations

from pathlib import Path

import cantools

from rigdaq.canmodel import codec, dbc
from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config import load_rig

from ..virtual_run import RIG, record_virtual_run
from .conftest import DBC

SEQUENCE = """\
rigdaq: sequence/1
name: compile-once
description: "tare only"
steps:
  - tare: {duration: 1 s}
"""


def _forget_compiles() -> None:
    dbc._compile.cache_clear()
    dbc._load_cached.cache_clear()
    codec._decoder_cached.cache_clear()


def test_a_stepped_virtual_run_compiles_each_dbc_once(tmp_path: Path) -> None:
    _forget_compiles()
    record_virtual_run(tmp_path, SEQUENCE, "rigdaq-test-compile-once")
    compiles = dbc._compile.cache_info()
    loads = dbc._load_cached.cache_info()
    dbcs = {b.dbc.resolve() for b in load_rig(RIG).can.buses}
    assert len(dbcs) == 1
    assert compiles.misses == len(dbcs), compiles
    assert loads.misses == len(dbcs), loads
    # the rig's decoder, the virtual rig's decoder and its actuator, amplifier and setpoint
    # encoders all asked for it
    assert compiles.hits >= 4, compiles


def test_the_encoder_wraps_the_decoders_compiled_layouts() -> None:
    dec = BlockDecoder.cached(DBC)
    assert BlockEncoder(DBC).decoder is dec
    assert BlockEncoder(dec).decoder is dec
    assert BlockEncoder(dec.db).decoder.compiled is dec.compiled
    assert BlockDecoder(DBC).compiled is dec.compiled


def test_equal_message_sets_share_a_compile_and_a_changed_one_does_not() -> None:
    text = DBC.read_text()
    first = cantools.database.load_string(text, database_format="dbc")
    again = cantools.database.load_string(text, database_format="dbc")
    assert first is not again
    assert BlockDecoder(first).compiled is BlockDecoder(again).compiled
    # one signal's scale changed: a different layout, compiled anew
    changed = cantools.database.load_string(
        text.replace("(0.01,0)", "(0.02,0)", 1), database_format="dbc"
    )
    other = BlockDecoder(changed)
    assert other.compiled is not BlockDecoder(first).compiled
    scales = {
        s.name: (s.scale, t.scale)
        for k, lay in other.layouts.items()
        for s, t in zip(lay.signals, BlockDecoder(first).layouts[k].signals, strict=True)
        if s.scale != t.scale
    }
    assert list(scales.values()) == [(0.02, 0.01)], scales
