"""The virtual calibration bench: the stepped calibration-rig twin driven through real frames.

rigdaq's side sends FORCE_SETPOINT frames (one per sample, fresh counter and heartbeat each,
stamped with the sample time, encoded with ``BlockEncoder``) in blocks,
steps :class:`~rigdaq.sim.calrig.CalibrationRigSim` by the same block, then takes the CAL_AMP,
REF_CELL and ACTUATOR_FB frames off its own bus, records them (``rx``; the setpoints as ``tx``)
and decodes them with :class:`~rigdaq.bus.samples.SampleDecoder`. A python-can ``virtual`` bus
delivers synchronously, so after a step every frame of it has arrived: no thread, no waiting,
and the whole procedure runs as fast as the machine allows (deterministic for a given seed).

Simulator code, so it lives in sim/: the command handler (``rigdaq calibrate --virtual``)
chooses it with :func:`virtual_bench`; the hardware path (:mod:`rigdaq.calibrate.busbench`)
shares the helpers of :mod:`rigdaq.calibrate.bench` and imports no simulator code.
"""

from __future__ import annotations

import itertools
import time

import can
import numpy as np

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.open import open_bus
from rigdaq.bus.samples import SampleDecoder
from rigdaq.bus.setpoint import MODE_RUN as RUN
from rigdaq.bus.setpoint import Setpoint, next_setpoints
from rigdaq.calibrate.bench import FrameSink, phase_data, reference_overload_column
from rigdaq.calibrate.cell import BenchChoice
from rigdaq.calibrate.phases import Phase, PhaseData
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config.calrig import CalibrationRig
from rigdaq.config.can import BusConfig, on_channel
from rigdaq.config.truth import CalSimTruth, load_calsim
from rigdaq.errors import BusError, CalibrationError
from rigdaq.sim.calrig import CalibrationRigSim

_counter = itertools.count()


def private_channel() -> str:
    """A virtual channel name no other session in this process uses."""
    return f"rigdaq-cal-{time.time_ns():x}-{next(_counter)}"


def virtual_truth(calrig: CalibrationRig, cell: str) -> CalSimTruth:
    """The virtual calibration rig's truth, refusing a cell it does not simulate."""
    if calrig.simulation is None:
        raise CalibrationError(f"{calrig.path} has no simulation file for --virtual")
    truth = load_calsim(calrig.simulation)
    if cell not in truth.cells:
        raise CalibrationError(
            f"unknown cell {cell!r}: the virtual rig simulates " + ", ".join(sorted(truth.cells))
        )
    return truth


def virtual_bench(
    calrig: CalibrationRig,
    cell: str,
    truth: CalSimTruth | None = None,
    *,
    fault: str | None = None,
    channel: str | None = None,
) -> BenchChoice:
    """The virtual calibration rig with ``cell`` mounted as the bench of a calibration
    (``rigdaq calibrate --virtual``): ``truth`` or the rig file's simulation, ``fault`` one of
    :class:`VirtualBench`'s, on ``channel`` (default: a private one)."""
    truth = truth if truth is not None else virtual_truth(calrig, cell)
    if cell not in truth.cells:
        raise CalibrationError(f"unknown cell {cell!r}: not simulated by the virtual rig")
    return BenchChoice(
        lambda sink: VirtualBench(calrig, cell, truth, fault=fault, channel=channel, sink=sink),
        virtual=True,
        fault=fault,
    )


class VirtualBench:
    """A calibration session on the virtual calibration rig (see the module docstring).

    Parameters
    ----------
    calrig : CalibrationRig
        The calibration rig file.
    cell : str
        The simulated cell mounted (a cell of ``truth``).
    truth : CalSimTruth
        The virtual rig's truth (``rigs/sim/calibration.sim.yaml``).
    fault : str, optional
        ``"disconnected"`` or ``"reversed"`` (refusal tests).
    channel : str, optional
        Virtual channel (default: a private one).
    block : int
        Samples per block of setpoints and of sim steps.
    sink : callable, optional
        ``sink(bus, frames, direction)`` gets every frame (the recorder's ``put_frames``).
    """

    def __init__(
        self,
        calrig: CalibrationRig,
        cell: str,
        truth: CalSimTruth,
        *,
        fault: str | None = None,
        channel: str | None = None,
        block: int = 2000,
        sink: FrameSink | None = None,
    ) -> None:
        self.config = on_channel(calrig.can, "virtual", channel or private_channel())
        sp = self.config.setpoint
        self.bus_name = sp.bus
        bus_cfg = self.config.bus(sp.bus)
        self.block = int(block)
        self.sink = sink
        self.rate = self.config.sample_rate
        self._buses: list[can.BusABC] = []
        try:
            sim_bus = self._open(bus_cfg)
            self.host = self._open(bus_cfg)
            self.sim = CalibrationRigSim(truth, cell, sim_bus, bus_cfg.dbc, self.rate, fault=fault)
        except BaseException:
            self.close()
            raise
        self.encoder = BlockEncoder(bus_cfg.dbc)
        self.message = sp.message
        self.decoder = SampleDecoder(self.config)
        self.overload_column = reference_overload_column(self.config)
        self.last = Setpoint(0.0, 0, 0, RUN)  # the setpoint rules' state

    def _open(self, cfg: BusConfig) -> can.BusABC:
        bus = open_bus(cfg, preserve_timestamps=True)  # frames keep the simulated time
        self._buses.append(bus)
        return bus

    def _setpoints(self, values: np.ndarray) -> list[can.Message]:
        n = values.size
        counter, beat = next_setpoints(self.last, n)  # the rules of the sender, for a block
        self.last = Setpoint(float(values[-1]), int(counter[-1]), int(beat[-1]), RUN)
        ts = self.sim.start_time + (self.sim.sample + np.arange(n)) / self.rate
        return self.encoder.encode_frames(
            self.message,
            {"force_cmd": values, "counter": counter, "heartbeat": beat, "mode": RUN},
            timestamps=ts,
            saturate=True,
        )

    def _receive(self) -> Frames:
        msgs = []
        while (msg := self.host.recv(0.0)) is not None:
            msgs.append(msg)
        return Frames.from_messages(msgs)

    def drive(self, phase: Phase) -> PhaseData:
        """Run one phase: its setpoints block by block; the samples it produced."""
        first = self.sim.sample
        blocks = []
        cmd = np.asarray(phase.command, dtype=float)
        for i in range(0, cmd.size, self.block):
            msgs = self._setpoints(cmd[i : i + self.block])
            for m in msgs:
                self.host.send(m)
            if self.sink is not None:
                self.sink(self.bus_name, msgs, "tx")
            self.sim.step(len(msgs))
            frames = self._receive()
            if self.sink is not None:
                self.sink(self.bus_name, frames, "rx")
            blocks.append(self.decoder.process({self.bus_name: frames}))
        blocks.append(self.decoder.flush())
        samples = SampleBlock.concatenate(blocks, self.decoder.columns)
        if not np.array_equal(samples.sample, first + np.arange(cmd.size)):
            raise BusError(
                f"phase {phase.name}: got {len(samples)} of {cmd.size} samples "
                f"(link health: {self.decoder.health})"
            )
        return phase_data(phase, samples, self.overload_column)

    def close(self) -> None:
        """Shut the session's buses down (idempotent)."""
        buses, self._buses = self._buses, []
        for b in buses:
            b.shutdown()

    def __enter__(self) -> VirtualBench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
