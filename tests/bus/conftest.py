"""Shared fixtures of the bus tests: the default rig's CAN section on a private virtual channel."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.can import BusConfig, CanConfig, ChannelSource, SetpointConfig

DBC = Path(__file__).resolve().parents[2] / "rigs" / "rigdaq.dbc"
FD_DBC = Path(__file__).resolve().parent / "fd.dbc"  # one 64-byte CAN FD frame for all 12 cells
FD_CELLS = ("L1", "L2", "L3", "L4", "L5", "L6", "L7", "L8", "L9", "L10", "L12", "L13")
CELLS = {
    "BRIDGE_F1": ("L1", "L2"),
    "BRIDGE_F2": ("L3", "L4"),
    "BRIDGE_F3": ("L5", "L6"),
    "BRIDGE_R1": ("L7", "L8"),
    "BRIDGE_R2": ("L9", "L10"),
    "BRIDGE_R3": ("L12", "L13"),
}
BRIDGES = tuple(CELLS)
_channel_ids = itertools.count()


def rig_config(channel: str, interface: str = "virtual", sample_rate: float = 500.0) -> CanConfig:
    """The default rig's CAN section (frames.md) on ``interface``/``channel``."""
    chans = [
        ChannelSource(cell, "rig", msg, sig)
        for msg, cells in CELLS.items()
        for cell, sig in zip(cells, ("ch_a", "ch_b"), strict=True)
    ]
    chans += [
        ChannelSource("displacement", "rig", "ACTUATOR_FB", "displacement"),
        ChannelSource("actuator_force", "rig", "ACTUATOR_FB", "force"),
    ]
    bus = BusConfig("rig", interface, channel, 1_000_000, False, DBC)
    return CanConfig((bus,), tuple(chans), SetpointConfig("rig", "SETPOINT", 500.0), sample_rate)


def fd_config(channel: str, interface: str = "virtual") -> CanConfig:
    """A CAN FD bus: the 12 cells in one 64-byte FD frame, the actuator in a classic one."""
    chans = [
        ChannelSource(cell, "rig", "BRIDGE_FD", f"ch_{i + 1:02d}")
        for i, cell in enumerate(FD_CELLS)
    ]
    chans += [
        ChannelSource("displacement", "rig", "ACTUATOR_FB", "displacement"),
        ChannelSource("actuator_force", "rig", "ACTUATOR_FB", "force"),
    ]
    bus = BusConfig("rig", interface, channel, 1_000_000, True, FD_DBC)
    return CanConfig((bus,), tuple(chans), SetpointConfig("rig", "SETPOINT", 500.0), 500.0)


def fd_frames(
    encoder: BlockEncoder, counters: np.ndarray, rng: np.random.Generator | None = None
) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Encoded BRIDGE_FD (n, 64) and ACTUATOR_FB (n, 8) frames of ``fd.dbc`` and their values."""
    rng = rng or np.random.default_rng(1)
    n = counters.size
    bridge = {f"ch_{i:02d}": np.round(rng.uniform(-3e-3, 3e-3, n), 9) for i in range(1, 13)}
    bridge["counter"] = counters % 4096
    act = {
        "displacement": np.round(rng.uniform(-0.1, 0.1, n), 6),
        "force": np.round(rng.uniform(-5e4, 5e4, n), 2),
        "counter": counters % 4096,
        "ready": np.ones(n),
    }
    return {
        "BRIDGE_FD": (encoder.encode("BRIDGE_FD", bridge), bridge),
        "ACTUATOR_FB": (encoder.encode("ACTUATOR_FB", act), act),
    }


@pytest.fixture
def channel() -> str:
    """A virtual channel name no other test uses."""
    return f"rigdaq-test-{next(_channel_ids)}"


@pytest.fixture
def config(channel: str) -> CanConfig:
    return rig_config(channel)


@pytest.fixture(scope="session")
def encoder() -> BlockEncoder:
    return BlockEncoder(DBC)


def sample_frames(
    encoder: BlockEncoder, counters: np.ndarray, rng: np.random.Generator | None = None
) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Encoded frames of every device message for the given sample counters.

    Returns message -> (frame bytes (n, 8), the physical values encoded).
    """
    rng = rng or np.random.default_rng(0)
    n = counters.size
    out = {}
    for msg in BRIDGES:
        vals = {
            "ch_a": np.round(rng.uniform(-3e-3, 3e-3, n), 9),
            "ch_b": np.round(rng.uniform(-3e-3, 3e-3, n), 9),
            "counter": counters % 4096,
        }
        out[msg] = (encoder.encode(msg, vals), vals)
    vals = {
        "displacement": np.round(rng.uniform(-0.1, 0.1, n), 6),
        "force": np.round(rng.uniform(-5e4, 5e4, n), 2),
        "counter": counters % 4096,
        "ready": np.ones(n),
    }
    out["ACTUATOR_FB"] = (encoder.encode("ACTUATOR_FB", vals), vals)
    return out


def interleave(frames: dict[str, tuple[np.ndarray, dict]], encoder: BlockEncoder) -> Iterator:
    """python-can messages of ``sample_frames`` output, sample by sample."""
    import can

    ids = {m: encoder.decoder.message(m).frame_id for m in frames}
    fd = {m: encoder.decoder.message(m).is_fd for m in frames}
    n = next(iter(frames.values()))[0].shape[0]
    for i in range(n):
        for m, (data, _) in frames.items():
            yield can.Message(
                arbitration_id=ids[m], is_extended_id=False, is_fd=fd[m], data=data[i].tobytes()
            )
