"""Synthetic frames of the default rig (docs/bus.md) for tests and benchmarks of the recorder.

Not a rig simulation (that is :mod:`rigdaq.sim`): smooth made-up bridge ratios and actuator
values encoded with the DBC, one ACTUATOR_FB and six BRIDGE frames per sample with a shared
12-bit counter, plus the SETPOINT frames sent. Deterministic for a seed.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config.can import CanConfig

__all__ = ["SyntheticFrames"]

_BRIDGES = ("BRIDGE_F1", "BRIDGE_F2", "BRIDGE_F3", "BRIDGE_R1", "BRIDGE_R2", "BRIDGE_R3")


class SyntheticFrames:
    """Blocks of received (and sent) frames of the default rig, sample after sample.

    Parameters
    ----------
    can : CanConfig
        The rig's CAN section (one bus with the default DBC).
    start_ns : int
        Time of the first sample [ns since epoch].
    seed : int
        Noise seed.
    """

    def __init__(self, can: CanConfig, start_ns: int = 1_765_674_123_000_000_000, seed: int = 0):
        self.enc = BlockEncoder(can.buses[0].dbc)
        self.rate = can.sample_rate
        self.start_ns = start_ns
        self.rng = np.random.default_rng(seed)
        self.next_sample = 0
        self.ids = {
            m: self.enc.decoder.message(m).frame_id for m in (*_BRIDGES, "ACTUATOR_FB", "SETPOINT")
        }

    def block(self, n: int) -> tuple[Frames, Frames]:
        """The next ``n`` samples: (received frames, sent SETPOINT frames)."""
        k = self.next_sample + np.arange(n)
        self.next_sample += n
        t = self.start_ns + np.rint(k * (1e9 / self.rate)).astype(np.int64)
        x = -0.02 * (1 - np.cos(2 * np.pi * 0.25 * k / self.rate))
        counter = k % 4096
        msgs = {
            "ACTUATOR_FB": self.enc.encode(
                "ACTUATOR_FB",
                {"displacement": x, "force": 4e5 * x, "counter": counter, "ready": 1},
            )
        }
        for j, m in enumerate(_BRIDGES):
            noise = self.rng.normal(0, 2e-8, (2, n))
            msgs[m] = self.enc.encode(
                m,
                {
                    "ch_a": 1e-4 * (j + 1) * x / 0.04 + 1e-5 + noise[0],
                    "ch_b": -1e-4 * (j + 1) * x / 0.04 + 2e-5 + noise[1],
                    "counter": counter,
                },
            )
        names = list(msgs)
        per = len(names)
        data = np.zeros((n * per, 8), np.uint8)
        ids = np.zeros(n * per, np.uint32)
        times = np.repeat(t, per) + np.tile(np.arange(per) * 20_000, n)
        for i, m in enumerate(names):
            data[i::per] = msgs[m]
            ids[i::per] = self.ids[m]
        rx = Frames(times, ids, np.zeros(n * per, np.uint8), np.full(n * per, 8, np.uint8), data)
        sp = self.enc.encode(
            "SETPOINT", {"disp_cmd": x, "counter": k % 65536, "heartbeat": k % 256, "mode": 1}
        )
        tx = Frames(
            t - 100_000,
            np.full(n, self.ids["SETPOINT"], np.uint32),
            np.zeros(n, np.uint8),
            np.full(n, 8, np.uint8),
            sp,
        )
        return rx, tx

    def blocks(self, samples: int, per_block: int) -> Iterator[tuple[Frames, Frames]]:
        """``samples`` samples in blocks of ``per_block``."""
        done = 0
        while done < samples:
            m = min(per_block, samples - done)
            done += m
            yield self.block(m)
