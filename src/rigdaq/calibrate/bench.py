"""The virtual calibration bench: the stepped calibration-rig twin driven through real frames.

rigdaq's side sends FORCE_SETPOINT frames (one per sample, fresh counter and heartbeat each,
stamped with the sample time, encoded with ``BlockEncoder``) in blocks,
steps :class:`~rigdaq.sim.calrig.CalibrationRigSim` by the same block, then takes the CAL_AMP,
REF_CELL and ACTUATOR_FB frames off its own bus, records them (``rx``; the setpoints as ``tx``)
and decodes them with :class:`~rigdaq.bus.samples.SampleDecoder`. A python-can ``virtual`` bus
delivers synchronously, so after a step every frame of it has arrived: no thread, no waiting,
and the whole procedure runs as fast as the machine allows (deterministic for a given seed).

The simulator is one implementation of the bench, imported only when a virtual bench is made
(``rigdaq calibrate --virtual``); the hardware path (:mod:`rigdaq.calibrate.busbench`) uses the
helpers of this module and no simulator code.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import can
import numpy as np

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.open import open_bus
from rigdaq.bus.samples import SampleDecoder
from rigdaq.calibrate.phases import Phase, PhaseData
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config.calrig import CalibrationRig
from rigdaq.config.can import CanConfig
from rigdaq.errors import BusError

if TYPE_CHECKING:
    from rigdaq.config.truth import CalSimTruth

RUN = 1
_counter = itertools.count()

FrameSink = Callable[[str, Any, str], object]


def private_channel() -> str:
    """A virtual channel name no other session in this process uses."""
    return f"rigdaq-cal-{time.time_ns():x}-{next(_counter)}"


def on_bus(config: CanConfig, interface: str | None, channel: str | None) -> CanConfig:
    """The CAN section with every bus moved to ``interface`` / ``channel`` (where given)."""
    if interface is None and channel is None:
        return config
    first = config.bus(config.setpoint.bus)
    iface, chan = interface or first.interface, channel or first.channel
    return replace(
        config, buses=tuple(replace(b, interface=iface, channel=chan) for b in config.buses)
    )


def reference_overload_column(config: CanConfig) -> str:
    """The decoded column of the reference amplifier's overload bit."""
    ref = next(c for c in config.channels if c.name == "reference")
    return f"{ref.message}.overload"


def phase_data(phase: Phase, samples: SampleBlock, overload_column: str) -> PhaseData:
    """The columns the procedure needs, from the aligned samples of a phase."""
    over = samples.values.get(overload_column)
    return PhaseData(
        phase,
        samples.sample,
        samples["cell"],
        samples["reference"],
        np.zeros(len(samples), bool) if over is None else np.nan_to_num(over) > 0,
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
        from rigdaq.sim.calrig import CalibrationRigSim

        self.config = on_bus(calrig.can, "virtual", channel or private_channel())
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
        self.counter = 0
        self.heartbeat = 0

    def _open(self, cfg: Any) -> can.BusABC:
        bus = open_bus(cfg, preserve_timestamps=True)  # frames keep the simulated time
        self._buses.append(bus)
        return bus

    def _setpoints(self, values: np.ndarray) -> list[can.Message]:
        n = values.size
        counter = (self.counter + 1 + np.arange(n)) % 65536
        beat = (self.heartbeat + 1 + np.arange(n)) % 256
        self.counter, self.heartbeat = int(counter[-1]), int(beat[-1])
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
