"""Worst-case CAN bus load of a rig: frames/s x worst-case bits per frame over the bitrate.

Used by ``rigdaq check RIG``: a bus above :data:`MAX_LOAD` (80 %) is refused, since arbitration
delays of low-priority frames grow without bound as the load nears 100 %.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from rigdaq.config.can import CanConfig
from rigdaq.errors import BusError

__all__ = ["MAX_LOAD", "BusLoad", "check_bus_load", "frame_bits", "rig_bus_loads"]

MAX_LOAD = 0.8
_FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def frame_bits(length: int, *, extended: bool = False, fd: bool = False) -> int:
    """Worst-case bits on the wire of one data frame of ``length`` bytes, with bit stuffing.

    Notes
    -----
    Classical CAN (Davis et al. 2007): the g + 8n bits from SOF to the end of the CRC are
    stuffed, at worst one stuff bit per 4 after the first, floor((g + 8n - 1) / 4); 13 bits
    follow unstuffed (CRC and ACK delimiters, ACK slot, 7-bit EOF, 3-bit intermission), with
    g = 34 for 11-bit ids and 54 for 29-bit ids: 8n + 47 + floor((8n + 33) / 4), 135 bits for
    an 8-byte standard frame, 160 extended.

    CAN FD (conservative, every bit counted at the nominal rate, i.e. no bit-rate-switch credit):
    the 22 (11-bit id) or 41 (29-bit id) header bits and the data are stuffed dynamically as
    above; the CRC field (4-bit stuff count incl. parity, 17-bit CRC up to 16 bytes or 21-bit
    beyond) carries one fixed stuff bit per 4 bits plus one; then the 13 trailing bits.

    Examples
    --------
    >>> frame_bits(8), frame_bits(8, extended=True), frame_bits(0)
    (135, 160, 55)
    """
    if not fd:
        if not 0 <= length <= 8:
            raise ValueError(f"classical CAN carries 0..8 bytes, got {length}")
        g = (54 if extended else 34) + 8 * length
        return g + (g - 1) // 4 + 13
    if length not in _FD_LENGTHS:
        raise ValueError(f"CAN FD length must be one of {_FD_LENGTHS}, got {length}")
    g = (41 if extended else 22) + 8 * length
    crc = 4 + (17 if length <= 16 else 21)
    return g + (g - 1) // 4 + crc + math.ceil(crc / 4) + 13


@dataclass(frozen=True)
class BusLoad:
    """Worst-case load of one bus: frames/s, bits/s and the fraction of the bitrate."""

    bus: str
    frames_per_second: float
    bits_per_second: float
    bitrate: int

    @property
    def load(self) -> float:
        """Fraction of the bitrate used (1.0 = saturated)."""
        return self.bits_per_second / self.bitrate


def _load(bus: str, bitrate: int, frames: Iterable[tuple[float, int, bool, bool]]) -> BusLoad:
    fps = bps = 0.0
    for rate, length, ext, fd in frames:
        fps += rate
        bps += rate * frame_bits(length, extended=ext, fd=fd)
    return BusLoad(bus, fps, bps, bitrate)


def rig_bus_loads(config: CanConfig) -> dict[str, BusLoad]:
    """Worst-case load of every bus of a CAN section.

    Each DBC message (signal set, for a multiplexed one) feeding a channel is sent once per
    sample (``sample_rate``); so is the SYNC frame releasing the sync-framed messages of a bus,
    whoever sends it (another node, or rigdaq with ``produce_sync``, which is counted on its bus
    even where no channel is framed by it); the setpoint message at the setpoint rate. Lengths,
    id types and FD from the bus's decoder: its DBC and the TPDO messages of its CANopen nodes
    (every frame of a bus configured FD is counted as an FD frame).
    """
    frames: dict[str, dict[str, tuple[float, int, bool, bool]]] = {b.name: {} for b in config.buses}
    rate = config.sample_rate

    def add(bus: str, ref: str, per_second: float, signal: str | None = None) -> str:
        cfg = config.bus(bus)
        layout = cfg.codec().resolve(ref, signal)
        fd = layout.is_fd or cfg.fd
        frames[bus][layout.key] = (per_second, layout.length, layout.is_extended, fd)
        return layout.key

    for c in config.channels:
        mode, sync = config.bus(c.bus).framing(add(c.bus, c.message, rate, c.signal))
        if mode == "sync":
            add(c.bus, sync, rate)
    for b in config.buses:
        if b.produce_sync:
            add(b.name, b.produce_sync, rate)
    add(config.setpoint.bus, config.setpoint.message, config.setpoint.rate)
    return {b.name: _load(b.name, b.bitrate, frames[b.name].values()) for b in config.buses}


def check_bus_load(
    config: CanConfig, limit: float = MAX_LOAD, file: str | Path = "rig"
) -> dict[str, BusLoad]:
    """Every bus's load, or BusError naming each bus over ``limit`` (default 80 %)."""
    loads = rig_bus_loads(config)
    over = [b for b in loads.values() if b.load > limit]
    if over:
        what = "; ".join(
            f"bus {b.bus!r}: {b.frames_per_second:.0f} frames/s, {b.bits_per_second / 1e3:.0f} "
            f"kbit/s worst case = {100 * b.load:.1f} % of {b.bitrate / 1e3:.0f} kbit/s"
            for b in over
        )
        raise BusError(f"{file}: bus load above {100 * limit:.0f} %: {what}")
    return loads
