"""The per-poll data path of a run: advance the driver, poll it, convert, one Data record.

:class:`DataPath` holds the run's one live :class:`~rigdaq.record.process.Conversion` (the
same class ``rigdaq process`` re-derives the HDF5 with, so the live file and the reprocessed
one are equal): each poll's samples are converted here, once, and every subscriber gets the
result in the poll's frozen :class:`~rigdaq.sequence.records.Data`. It also keeps what the step
loop asks of the samples: their count, the window of the step just run, the tare and the
zero checks (the drift of each cell's zero over a signal), and the CANopen node faults seen so far.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.pipeline import ConvertedBlock, converter_for
from rigdaq.config.rig import Rig
from rigdaq.devices import Driver
from rigdaq.errors import RecordingError
from rigdaq.record.process import Conversion
from rigdaq.sequence.records import Data, NodeFault, Tare, ZeroCheck

__all__ = ["DataPath"]


class DataPath:
    """One :class:`Data` per poll of ``driver`` (see the module docstring); ``rate`` [Hz] is
    the sample clock the times ``t`` are on; ``keep_converted`` keeps every converted block."""

    def __init__(
        self, rig: Rig, driver: Driver, rate: float, *, keep_converted: bool = False
    ) -> None:
        self.driver, self.rate = driver, rate
        self.conversion = Conversion(converter_for(rig), driver.columns)
        self.keep_converted = keep_converted
        self.converted: list[ConvertedBlock] = []
        self.samples = 0
        self.last_sample: int | None = None
        self.node_faults: dict[str, str] = {}
        self._step_samples: list[int] = []
        self._zero: dict[str, dict[str, NDArray[np.float64]]] = {}
        self.drift: list[dict[str, Any]] = []

    def step(self, setpoints: NDArray[np.float64], mode: int) -> Data:
        """Command ``setpoints`` in ``mode``, then poll: the poll's converted Data."""
        self.driver.advance(setpoints, mode)
        return self.poll(mode)

    def poll(self, mode: int) -> Data:
        """What arrived since the last poll (after values commanded in ``mode``), converted."""
        got = self.driver.poll()
        sent = tuple(self.driver.sent())
        health = self.driver.health()
        s = got.samples
        parts = self.conversion.push(s)
        conv = ConvertedBlock.concatenate(parts) if parts else None
        if len(s):
            self._step_samples += [int(s.sample[0]), int(s.sample[-1])]
            self.last_sample = int(s.sample[-1])
        self.samples += sum(len(c) for c in parts)
        if self.keep_converted:
            self.converted += parts
        return Data(
            mode=mode,
            received=got.frames,
            sent_bus=self.driver.config.setpoint.bus,
            sent=sent,
            samples=s,
            t=s.sample.astype(float) / self.rate,
            converted=conv,
            commanded=self.driver.commanded(s) if conv is not None else np.zeros(0),
            health=health,
        )

    def new_faults(self, rec: Data) -> list[NodeFault]:
        """The CANopen nodes that faulted in ``rec`` (a poll with samples), each once."""
        if not len(rec):
            return []
        out = []
        nodes: dict[str, Any] = dict(rec.health.get("canopen", {}))
        for name, node in nodes.items():
            if node.get("fault") and name not in self.node_faults:
                self.node_faults[name] = node["fault"]
                out.append(NodeFault(name, node["fault"]))
        return out

    # --- the samples of a step
    def start_step(self) -> None:
        """A step begins: its window starts empty."""
        self._step_samples = []

    def window(self) -> tuple[int, int]:
        """Sample window of the step just run, without its first fifth (settling)."""
        if not self._step_samples:
            raise RecordingError("no samples arrived during the step")
        lo, hi = min(self._step_samples), max(self._step_samples) + 1
        return lo + (hi - lo) // 5, hi

    def tare(self) -> Tare:
        """Zero the cells over the window of the step just run (from the next sample on)."""
        f = self.conversion.tare(*self.window())
        return Tare(
            f["sample_start"], f["sample_stop"], f["applies_from"], tuple(f["offsets"]),
            tuple(f["cells"]),
        )  # fmt: skip

    def zero_check(self, label: str) -> ZeroCheck | None:
        """The zero check of the step ``label`` just run ("zero-check before|after SIGNAL"):
        the mean raw cell forces at rest before and after a signal; their difference is the
        drift, a ZeroCheck once both are measured (kept in :attr:`drift`)."""
        words = label.split()
        key, signal = words[2], words[-1]
        z = self._zero.setdefault(signal, {})
        z[key] = self.conversion.mean_raw(*self.window())
        if "before" not in z or "after" not in z:
            return None
        del self._zero[signal]
        cells = self.conversion.converter.cells
        drift = {c: float(a - b) for c, a, b in zip(cells, z["after"], z["before"], strict=True)}
        largest = max(map(abs, drift.values()))
        self.drift.append({"signal": signal, "drift": drift, "max_abs": largest})
        return ZeroCheck(signal, drift, largest)
