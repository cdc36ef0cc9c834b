"""Simulated bridge amplifiers: bridge ratios of one 6clc -> BRIDGE frames from the DBC.

Each 6clc has one amplifier sending three frames per tick of the shared sample clock (docs/bus.md):
``<prefix>1`` carries X1 (ch_a) and X2 (ch_b), ``<prefix>2`` Y and Z1, ``<prefix>3`` Z2 and Z3,
each with the 12-bit sample counter and the overload and sensor-fault bits. Ratios beyond the
frame's range (+-8.388 mV/V) saturate, as a real amplifier in overload does, with the overload
bit set. Frames are encoded by ``rigdaq.canmodel.encoder.BlockEncoder`` straight from the DBC.
"""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder

FRONT_MESSAGES = ("BRIDGE_F1", "BRIDGE_F2", "BRIDGE_F3")
REAR_MESSAGES = ("BRIDGE_R1", "BRIDGE_R2", "BRIDGE_R3")
"""The default BRIDGE frames of ``rigs/rigdaq.dbc``: three 2-channel amplifiers a 6clc."""
COUNTER_BITS = 12
COUNTER_MODULUS = 1 << COUNTER_BITS


class BridgeAmplifier:
    """The amplifier of one 6clc (six bridge channels in three frames).

    Parameters
    ----------
    dbc : str, Path or BlockDecoder
        The rig's DBC (``rigs/rigdaq.dbc``).
    messages : tuple of three str
        DBC message names, e.g. ``("BRIDGE_F1", "BRIDGE_F2", "BRIDGE_F3")``.
    """

    def __init__(self, dbc: str | Path | BlockDecoder, messages: tuple[str, str, str]) -> None:
        decoder = dbc if isinstance(dbc, BlockDecoder) else BlockDecoder(dbc)
        self.encoder = BlockEncoder(decoder.db)
        self.layouts = tuple(decoder.message(m) for m in messages)
        self.messages = messages

    def frames(
        self,
        counter: ArrayLike,
        ratios: ArrayLike,
        overload: ArrayLike | None = None,
        fault: ArrayLike | None = None,
        timestamps: ArrayLike | None = None,
    ) -> list[list[can.Message]]:
        """Frames of a block of n samples: ``out[i]`` is the list of three frames of sample i.

        Parameters
        ----------
        counter : array_like, (n,)
            Sample numbers (sent modulo 4096).
        ratios : array_like, (n, 6)
            Bridge ratios [V/V] in cell order X1, X2, Y, Z1, Z2, Z3.
        overload, fault : array_like of bool, (n, 6), optional
            Status bits per channel (overload is also set wherever a ratio saturates).
        timestamps : array_like, (n,), optional
            Sample times [s] (kept by a virtual bus with ``preserve_timestamps``).
        """
        r = np.atleast_2d(np.asarray(ratios, dtype=np.float64))
        n = r.shape[0]
        over = self._bits(overload, n) | self._saturated(r)
        bad = self._bits(fault, n)
        c = np.asarray(counter, dtype=np.int64) % COUNTER_MODULUS
        per_message = [
            self.encoder.encode_frames(
                name,
                {
                    "ch_a": r[:, 2 * j],
                    "ch_b": r[:, 2 * j + 1],
                    "counter": c,
                    "overload_a": over[:, 2 * j].astype(np.int64),
                    "overload_b": over[:, 2 * j + 1].astype(np.int64),
                    "fault_a": bad[:, 2 * j].astype(np.int64),
                    "fault_b": bad[:, 2 * j + 1].astype(np.int64),
                },
                timestamps=timestamps,
                saturate=True,
            )
            for j, name in enumerate(self.messages)
        ]
        return [list(frames) for frames in zip(*per_message, strict=True)]

    def _saturated(self, ratios: NDArray[np.float64]) -> NDArray[np.bool_]:
        sig = self.layouts[0].signal("ch_a")
        lo, hi = sig.raw_min * sig.scale + sig.offset, sig.raw_max * sig.scale + sig.offset
        return (ratios < lo) | (ratios > hi)

    @staticmethod
    def _bits(bits: ArrayLike | None, n: int) -> NDArray[np.bool_]:
        if bits is None:
            return np.zeros((n, 6), dtype=bool)
        return np.broadcast_to(np.asarray(bits, dtype=bool), (n, 6))
