"""Vectorised block encoding of CAN messages (numpy): the inverse of the block decoder.

:class:`BlockEncoder` packs physical (or raw) signal values into frame bytes with the layouts
a :class:`~rigdaq.canmodel.codec.BlockDecoder` compiled, for the setpoint stream, the virtual
rig and tests; cantools' ``Message.encode`` rounds and range-checks the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import can
import cantools
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.dbc import SignalLayout
from rigdaq.errors import SignalError

__all__ = ["BlockEncoder"]

#: Bytes of zero padding after the widest frame, so that every 8-byte window fits.
_PAD = 8


def _check_range(
    name: str, raw: NDArray[Any], sig: SignalLayout, saturate: bool, exact: bool = True
) -> NDArray[Any]:
    lo: float = sig.raw_min
    hi: float = sig.raw_max
    if not exact:
        # float64 rounds 2^63 - 1 up to 2^63: use the largest float that still fits
        lo_f, hi_f = float(lo), float(hi)
        lo = lo_f if int(lo_f) >= lo else np.nextafter(lo_f, 0.0)
        hi = hi_f if int(hi_f) <= hi else np.nextafter(hi_f, 0.0)
    if saturate:
        return np.clip(raw, lo, hi)
    bad = (raw < lo) | (raw > hi)
    if bad.any():
        v = raw[bad][0]
        raise SignalError(
            f"{name}.{sig.name}: raw value {v} outside [{sig.raw_min}, {sig.raw_max}]"
        )
    return raw


def _float_bits(value: NDArray, sig: SignalLayout, scaling: bool) -> NDArray[np.uint64]:
    """IEEE bits of a float signal: (value - offset) / scale as float32 or float64."""
    v = np.asarray(value, np.float64)
    raw = (v - sig.offset) / sig.scale if scaling and not sig.is_integer else v
    if sig.length == 64:
        return raw.view(np.uint64)
    return raw.astype(np.float32).view(np.uint32).astype(np.uint64)


class BlockEncoder:
    """Vectorised encoder, the inverse of :class:`BlockDecoder` (tests, virtual rig, setpoints).

    Physical values are converted as cantools does: raw = round((value - offset) / scale), with
    round-half-to-even; out-of-range values raise :class:`~rigdaq.errors.SignalError` unless
    ``saturate=True`` clips them to the representable range (as an amplifier in overload does).

    It wraps a decoder's compiled layouts: the decoder given, the cached decoder of a DBC file
    (:meth:`BlockDecoder.cached`) or a decoder of a database, whose compile is shared by every
    database of the same messages (:func:`~rigdaq.canmodel.dbc.compile_layouts`).
    """

    def __init__(self, db: BlockDecoder | cantools.database.can.Database | str | Path) -> None:
        if isinstance(db, BlockDecoder):
            self.decoder = db
        elif isinstance(db, str | Path):
            self.decoder = BlockDecoder.cached(db)
        else:
            self.decoder = BlockDecoder(db)

    def encode(
        self,
        name: str,
        signals: Mapping[str, ArrayLike],
        *,
        scaling: bool = True,
        saturate: bool = False,
    ) -> NDArray[np.uint8]:
        """Frame bytes (n, length) uint8 for message ``name``; missing signals are 0 raw.

        Scalars broadcast against the arrays given; unknown signal names raise KeyError.
        """
        layout = self.decoder.message(name)
        known = {s.name for s in layout.signals}
        extra = set(signals) - known
        if extra:
            raise KeyError(f"{name} has no signal(s) {sorted(extra)}")
        signals = {**dict(layout.selector), **signals}
        arrays = np.broadcast_arrays(*(np.asarray(v) for v in signals.values()))
        values = dict(zip(signals, arrays, strict=True))
        n = arrays[0].size if arrays else 0
        out = np.zeros((n, layout.length + _PAD), np.uint8)
        for sig in layout.signals:
            if sig.name in values:
                self._pack(out, name, sig, values[sig.name].reshape(n), scaling, saturate)
        return out[:, : layout.length]

    @staticmethod
    def _pack(
        out: NDArray[np.uint8],
        name: str,
        sig: SignalLayout,
        value: NDArray,
        scaling: bool,
        saturate: bool,
    ) -> None:
        v = np.asarray(value)
        if sig.is_float:
            raw = _float_bits(v, sig, scaling)
        elif v.dtype.kind in "iu" and (sig.is_integer or not scaling):
            raw = _check_range(name, v, sig, saturate)
        else:
            v = v.astype(np.float64)
            raw_f = np.round((v - sig.offset) / sig.scale) if scaling else v
            if not np.all(np.isfinite(raw_f)):
                raise SignalError(f"{name}.{sig.name}: non-finite value")
            raw_f = _check_range(name, raw_f, sig, saturate, exact=False)
            raw = raw_f.astype(np.int64 if sig.signed else np.uint64)
        word = (raw.astype(np.uint64) & np.uint64((1 << sig.length) - 1)) << np.uint64(sig.shift)
        dt = ">u8" if sig.big_endian else "<u8"
        out[:, sig.byte : sig.byte + 8] |= word.astype(dt).view(np.uint8).reshape(-1, 8)

    def encode_frames(
        self,
        name: str,
        signals: Mapping[str, ArrayLike],
        *,
        timestamps: ArrayLike | None = None,
        channel: str | None = None,
        saturate: bool = False,
    ) -> list[can.Message]:
        """python-can messages for message ``name``, one per row of the signal arrays."""
        layout = self.decoder.message(name)
        data = self.encode(name, signals, saturate=saturate)
        ts = np.zeros(len(data)) if timestamps is None else np.broadcast_to(timestamps, len(data))
        return [
            can.Message(
                timestamp=float(t),
                arbitration_id=layout.frame_id,
                is_extended_id=layout.is_extended,
                is_fd=layout.is_fd,
                data=row.tobytes(),
                channel=channel,
            )
            for t, row in zip(ts, data, strict=True)
        ]
