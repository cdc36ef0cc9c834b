"""Bus load against a hand count, and the 80 % refusal."""

from __future__ import annotations

import dataclasses

import pytest

from rigdaq.bus.busload import check_bus_load, frame_bits, rig_bus_loads
from rigdaq.errors import BusError

from .conftest import rig_config


def test_frame_bits_hand_count() -> None:
    # 8-byte standard frame: SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + data 64 + CRC 15
    # = 98 stuffable bits -> at most floor(97 / 4) = 24 stuff bits; + CRC delim 1, ACK 2,
    # EOF 7, IFS 3 = 13 -> 135.
    assert frame_bits(8) == 98 + 24 + 13 == 135
    # extended: + SRR 1 + IDE->r1 + 18 id bits: 118 stuffable -> 29 stuff bits.
    assert frame_bits(8, extended=True) == 118 + 29 + 13 == 160
    assert frame_bits(0) == 34 + 8 + 13
    assert [frame_bits(n) for n in range(9)] == [8 * n + 47 + (8 * n + 33) // 4 for n in range(9)]
    assert frame_bits(64, fd=True) > frame_bits(8, fd=True) > frame_bits(8)
    with pytest.raises(ValueError):
        frame_bits(9)
    with pytest.raises(ValueError):
        frame_bits(9, fd=True)


def test_default_rig_load_is_54_percent() -> None:
    load = rig_bus_loads(rig_config("x"))["rig"]
    assert load.frames_per_second == 8 * 500
    assert load.bits_per_second == 4000 * 135
    assert load.load == pytest.approx(0.54)
    assert check_bus_load(rig_config("x"))["rig"].load == pytest.approx(0.54)


def test_refuses_above_80_percent() -> None:
    # 7 device frames at 800 Hz + setpoints at 500 Hz: 6,100 frames/s x 135 = 82.35 %
    cfg = rig_config("x", sample_rate=800.0)
    assert rig_bus_loads(cfg)["rig"].load == pytest.approx(6100 * 135 / 1e6)
    with pytest.raises(BusError, match=r"82\.3 %"):
        check_bus_load(cfg)
    slow = dataclasses.replace(cfg.buses[0], bitrate=500_000)
    with pytest.raises(BusError, match="rig"):
        check_bus_load(dataclasses.replace(rig_config("x"), buses=(slow,)))


@pytest.mark.parametrize("producer", ["amplifier", "rigdaq"])
def test_sync_frames_are_counted_once_per_sample(producer) -> None:
    """rigs/ampf-sync.yaml: six float amplifier frames, ACTUATOR_FB and the SYNC (no data, 55
    bits) a sample, whoever sends the SYNC, and the setpoint."""
    from dataclasses import replace
    from pathlib import Path

    from rigdaq.config import load_rig

    rig = load_rig(Path(__file__).resolve().parents[2] / "rigs" / "ampf-sync.yaml")
    cfg = rig.can
    if producer == "rigdaq":
        cfg = replace(cfg, buses=tuple(replace(b, produce_sync="SYNC") for b in cfg.buses))
    load = rig_bus_loads(cfg)["rig"]
    assert load.frames_per_second == 9 * 500
    assert load.bits_per_second == 500 * (8 * frame_bits(8) + frame_bits(0))
