"""The bench contract: what every calibration bench must do, run over the virtual bench (the
stepped calibration-rig twin, in this process) and the bus bench (real time, against
``rigdaq emulate rigs/calibration.yaml --cell L4`` in another process over ``udp_multicast``),
as tests/contract.py does for the drivers.

Helpers only; the tests are in tests/calibrate/test_bench_contract.py. Both benches get the
same rig file (tests/calibrate/hardware.py: 50 Hz, the simulated actuator's watchdogs
``HOST_SCALE`` times the real ones) and the same truth.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rigdaq.bus.setpoint import SetpointCodec
from rigdaq.calibrate.busbench import BusBench
from rigdaq.calibrate.phases import Phase
from rigdaq.canmodel.frames import Frames
from rigdaq.config.calrig import CalibrationRig, load_calibration_rig
from rigdaq.config.truth import load_calsim
from rigdaq.sim.calbench import VirtualBench
from rigdaq.sim.faults import Stall

from .calibrate.hardware import calrig_file
from .contract import HOST_SCALE, Emulated, udp_channel

CELL = "L4"
RATE = 50.0
KINDS = ["virtual", "bus"]


def load_phase(rate: float, force: float = -5000.0) -> Phase:
    """Rest 1 s, ramp to ``force`` [N] in 1 s, dwell 1.5 s, ramp back in 1 s, rest 0.5 s."""
    ramp = np.linspace(0.0, force, int(rate))
    command = np.concatenate(
        [np.zeros(int(rate)), ramp, np.full(int(1.5 * rate), force), ramp[::-1], np.zeros(25)]
    )
    return Phase("load", "check", command)


class Sink:
    """The recorder's place: every (bus, frames, direction) a bench hands over."""

    def __init__(self) -> None:
        self.tx: list[Any] = []
        self.rx: list[Frames] = []

    def __call__(self, bus: str, frames: Any, direction: str) -> None:
        assert bus == "cal" and direction in ("tx", "rx"), (bus, direction)
        (self.tx if direction == "tx" else self.rx).append(frames)

    def sent(self) -> list[Any]:
        return [m for part in self.tx for m in part]

    def received(self) -> int:
        return sum(len(f) for f in self.rx)


class BenchLink:
    """One calibration bench of ``kind`` (``virtual`` or ``bus``) on a fresh rig file in ``tmp``.

    ``silence()`` makes the rig fall silent (the emulator killed; the virtual rig's frames
    stalled for good); ``emulator`` is the bus bench's ``rigdaq emulate``.
    """

    def __init__(self, kind: str, tmp: Path) -> None:
        self.kind, self.sink = kind, Sink()
        self.rig_path = calrig_file(tmp, "udp_multicast", udp_channel(), RATE, HOST_SCALE)
        self.calrig: CalibrationRig = load_calibration_rig(self.rig_path)
        self.emulator: Emulated | None = None
        self.bench: Any = None
        if kind == "bus":
            self.emulator = Emulated(self.rig_path, "--cell", CELL)

    def open(self) -> Any:
        if self.kind == "virtual":
            assert self.calrig.simulation is not None
            truth = load_calsim(self.calrig.simulation)
            self.bench = VirtualBench(self.calrig, CELL, truth, sink=self.sink)
        else:
            self.bench = BusBench(self.calrig, sink=self.sink)
        return self.bench

    def codec(self) -> SetpointCodec:
        cfg = self.calrig.can
        return SetpointCodec(cfg.bus(cfg.setpoint.bus).dbc, cfg.setpoint.message)

    def silence(self) -> None:
        if self.emulator is not None:
            self.emulator.kill()
        else:
            sim = self.bench.sim
            sim.inject(Stall(sim.sample, 1 << 30))

    def close(self) -> None:
        bench, self.bench = self.bench, None
        try:
            if bench is not None:
                bench.close()
        finally:
            if self.emulator is not None:
                self.emulator.stop()
