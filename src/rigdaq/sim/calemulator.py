"""The virtual calibration rig as a stand-alone process (``rigdaq emulate rigs/calibration.yaml``).

The calibration rig file's simulation truth (``rigs/sim/calibration.sim.yaml``) runs one mounted
cell (``--cell``) on its own real-time sample clock (:class:`rigdaq.sim.calrig.CalibrationRigSim`)
and speaks the frames of ``rigs/calibration.dbc``: FORCE_SETPOINT in, CAL_AMP (the cell's bridge),
REF_CELL (the reference cell) and ACTUATOR_FB (with ready, interlock and tripped bits) out, with
the actuator's heartbeat and counter watchdogs. The faults are those of the leg rig's emulator
(:mod:`rigdaq.sim.emulator`); ``amplifier-stop`` takes ``amplifier=cell`` (CAL_AMP, the default)
or ``amplifier=reference`` (REF_CELL). Event lines and the summary are the leg rig's.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable
from typing import TextIO

from rigdaq.config.calrig import CalibrationRig
from rigdaq.config.truth import load_calsim
from rigdaq.errors import ConfigError
from rigdaq.sim.calrig import CalibrationRigSim
from rigdaq.sim.emulator import Emulator, FaultSpec, Interlock
from rigdaq.sim.faults import DropFrames, Fault

AMPLIFIERS = {"cell": "CAL_AMP", "reference": "REF_CELL"}
"""``amplifier-stop`` targets on the calibration rig: the cell's amplifier and the reference's."""
_FOREVER = 1 << 40  # samples: "for=0"


class CalibrationEmulator(Emulator):
    """A calibration rig file's virtual twin with ``cell`` mounted, on a python-can bus.

    Parameters as :class:`~rigdaq.sim.emulator.Emulator`, with the calibration rig file and the
    mounted cell (a cell of its simulation file) instead of a rig file.
    """

    rig: CalibrationRigSim  # type: ignore[assignment]  # the calibration rig, not the leg rig

    def __init__(
        self,
        calrig: CalibrationRig,
        cell: str,
        *,
        interface: str | None = None,
        channel: str | None = None,
        faults: Iterable[FaultSpec] = (),
        on_signal: Iterable[FaultSpec] = (),
        out: TextIO | None = None,
    ) -> None:
        from rigdaq.bus.open import open_bus
        from rigdaq.config.can import on_channel

        if calrig.simulation is None:
            raise ConfigError(calrig.path, "simulation", None, "a simulation file to emulate")
        truth = load_calsim(calrig.simulation)
        if cell not in truth.cells:
            raise ConfigError(
                calrig.simulation, "cells", cell, "one of " + ", ".join(sorted(truth.cells))
            )
        self.config = on_channel(calrig.can, interface, channel)
        self.bus_cfg = self.config.bus(self.config.setpoint.bus)
        self.rate = self.config.sample_rate
        self.cell = cell
        self.amplifiers = {"front": (AMPLIFIERS["cell"],), "rear": (AMPLIFIERS["reference"],)}
        self.framing = "force setpoints in, cell and reference bridge frames out"
        self.on_signal = tuple(on_signal)
        for spec in (*faults, *self.on_signal):
            _amplifier(spec)  # refused now, not when the signal comes
        self._out = out
        self._interlocks: list[Interlock] = []
        self._lock = threading.Lock()
        self.rig = CalibrationRigSim(
            truth, cell, open_bus(self.bus_cfg), self.bus_cfg.dbc, self.rate
        )
        for fault in self._add(faults, 0):
            self.rig.inject(fault)
        self._state: tuple[object, ...] = ()
        self.events: list[str] = []

    def _faults(self, spec: FaultSpec, first: int) -> list[Fault | Interlock]:
        message = _amplifier(spec)
        if message is None:
            return super()._faults(spec, first)
        start = first + round(spec.at * self.rate)
        n = round(spec.duration * self.rate) if spec.duration > 0 else _FOREVER
        return [DropFrames(message, start, n)]


def _amplifier(spec: FaultSpec) -> str | None:
    """The message an ``amplifier-stop`` fault silences (None for the other kinds)."""
    if spec.kind != "amplifier-stop":
        return None
    which = spec.options.get("amplifier", "cell")
    if which not in AMPLIFIERS:
        raise ConfigError("--fault", f"{spec.text}: amplifier", which, "cell or reference")
    return AMPLIFIERS[which]
