"""The recorder's decoded channels: samples decimated to a display rate, one JSON message each.

``/decoded/<name>`` (schema ``rigdaq.Samples``) carries the decoded channels at the display
rate (about 50 Hz) for Foxglove and quick looks; the HDF5 run file holds every sample. The
writer thread takes the queued sample blocks of one turn together (:func:`batches`) and
decimates them at once (:class:`Decimator`): one row table, one NaN check and one record build
per turn, not per sample or per value.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["SAMPLES_SCHEMA", "Decimator", "batches"]

SAMPLES_SCHEMA: dict[str, Any] = {
    "title": "rigdaq.Samples",
    "type": "object",
    "description": "Decoded channels at the display rate, SI units; null where missing.",
    "properties": {"t_ns": {"type": "integer"}},
    "additionalProperties": {"type": ["number", "null"]},
}
Columns = Mapping[str, NDArray[np.float64]]


def batches(
    items: Sequence[tuple[str, NDArray[np.int64], Columns]],
) -> Iterator[tuple[str, NDArray[np.int64], dict[str, NDArray[np.float64]]]]:
    """Consecutive (topic, t_ns, columns) items of one topic and one set of columns joined
    into one (topic, t_ns, columns) each, in order."""
    k = 0
    while k < len(items):
        topic, keys = items[k][0], items[k][2].keys()
        end = k + 1
        while end < len(items) and items[end][0] == topic and items[end][2].keys() == keys:
            end += 1
        run = items[k:end]
        t = np.concatenate([i[1] for i in run])
        yield topic, t, {c: np.concatenate([i[2][c] for i in run]) for c in keys}
        k = end


class Decimator:
    """The first sample of each display period, per topic, as JSON messages.

    Parameters
    ----------
    rate : float
        [Hz] the display rate: a sample is kept when it opens a new period of 1/rate on the
        wall clock (its ``t_ns``) after the last one kept.
    """

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self._next_tick: dict[str, int] = {}

    def messages(
        self, topic: str, t: NDArray[np.int64], cols: Columns
    ) -> tuple[list[int], list[bytes]]:
        """The log times [ns] and JSON payloads of the samples of ``topic`` kept."""
        if t.size == 0:
            return [], []
        tick = (t.astype(np.float64) * (self.rate / 1e9)).astype(np.int64)
        nxt = self._next_tick.get(topic, int(tick[0]))
        first = np.flatnonzero((tick >= nxt) & (np.diff(tick, prepend=tick[0] - 1) != 0))
        if not first.size:
            return [], []
        self._next_tick[topic] = int(tick[first[-1]]) + 1
        names = list(cols)
        table = np.column_stack([cols[c][first] for c in names] or [np.empty(first.size)])
        rows = table.tolist()
        if not np.isfinite(table).all():  # JSON has no NaN: null where missing
            rows = [[v if math.isfinite(v) else None for v in r] for r in rows]
        times: list[int] = t[first].tolist()
        payloads = [
            json.dumps({"t_ns": ti, **dict(zip(names, row, strict=False))}).encode()
            for ti, row in zip(times, rows, strict=True)
        ]
        return times, payloads
