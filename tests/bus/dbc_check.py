"""Frame-by-frame comparison of the block decoder with cantools (shared by the codec tests)."""

from __future__ import annotations

import math

import cantools
import numpy as np

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.frames import Frames


def _same(ours: object, ref: object) -> bool:
    if isinstance(ref, float) and math.isnan(ref):
        return isinstance(ours, float) and math.isnan(ours)
    return ours == ref


def _item(a: np.ndarray, j: int) -> object:
    return float(a[j]) if a.dtype.kind == "f" else int(a[j])


def message_block(msg: cantools.database.can.Message, data: np.ndarray) -> Frames:
    """Frames of ``msg`` with the given bytes, as the receive side packs them."""
    n = data.shape[0]
    return Frames.from_arrays(
        np.zeros(n, np.int64),
        np.full(n, msg.frame_id, np.uint32),
        msg.length,
        data,
        extended=bool(msg.is_extended_frame),
    )


def check_against_cantools(db: cantools.database.can.Database, rng: np.random.Generator) -> int:
    """Decode random frames of every message both ways; returns the frames compared.

    Every frame cantools decodes is in exactly one signal set of :meth:`BlockDecoder.split`,
    with cantools' signal names and values (scaled and raw); every frame cantools refuses
    (a multiplexer value of no signal set) is left out and counted; every frame of a message
    the block decoder cannot compile is counted with its reason.
    """
    dec = BlockDecoder(db)
    compared = 0
    for msg in db.messages:
        n = int(rng.integers(1, 24))
        width = 8 if msg.length <= 8 else 64
        data = np.zeros((n, width), np.uint8)
        data[:, : msg.length] = rng.integers(0, 256, (n, msg.length), dtype=np.uint8)
        block = message_block(msg, data)
        rejected: dict[tuple[str, str], int] = {}
        split = dec.split(block, rejected)
        where = {r: k for k, rows in split.items() for r in rows.tolist()}
        assert len(where) == sum(r.size for r in split.values())
        if (msg.frame_id, bool(msg.is_extended_frame)) in dec.compiled.unsupported_ids:
            assert not split and sum(rejected.values()) == n
            continue
        scaled = {k: dec.decode_rows(k, block, split[k]) for k in split}
        raw = {k: dec.decode_rows(k, block, split[k], scaling=False) for k in split}
        pos = {k: {r: j for j, r in enumerate(split[k].tolist())} for k in split}
        refused = 0
        for i in range(n):
            frame = bytes(data[i, : msg.length])
            try:
                ref = msg.decode(frame, decode_choices=False)
                ref_raw = msg.decode(frame, decode_choices=False, scaling=False)
            except cantools.database.DecodeError:
                assert i not in where, (msg.name, frame.hex())
                refused += 1
                continue
            key, j = where[i], pos[where[i]][i]
            assert set(ref) == {s.name for s in dec.layouts[key].signals}, (msg.name, key)
            for name, value in ref.items():
                assert _same(_item(scaled[key][name], j), value), (key, name, frame.hex())
                assert _same(_item(raw[key][name], j), ref_raw[name]), (key, name, frame.hex())
            compared += 1
        assert sum(rejected.values()) == refused
    return compared
