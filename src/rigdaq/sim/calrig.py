"""The virtual calibration rig: a uni-axial cell in series with a reference cell, force control.

Kat (2012, App. A.1): the cell under calibration and a dead-weight-calibrated reference cell carry
the same force in a servo-hydraulic actuator. The simulated cell has a true modulus and area
(from ``rigs/sim/calibration.sim.yaml``, never from ``calibration/``), bridge noise, and the
residual-stress behaviour the thesis saw: after the first load a new cell no longer returns to
the reference's zero; the offset fades with load cycles (e-folding ``decay_cycles``), so the
shakedown procedure is exercised for real. Faults for the refusal tests: a disconnected cell
(flat output) and reversed polarity.

Stepped like :class:`rigdaq.sim.rig.VirtualRig`: :meth:`CalibrationRigSim.step` takes the
FORCE_SETPOINT frames waiting on its bus, advances the actuator and sends CAL_AMP, REF_CELL and
ACTUATOR_FB frames (with the servo's ready, interlock and tripped bits) stamped with simulated
time. Or in real time (:meth:`CalibrationRigSim.start`, what ``rigdaq emulate
rigs/calibration.yaml`` runs): a thread runs the sample clock (:mod:`rigdaq.sim.clock`, the
clock and fault scheduler the leg rig's twin shares), the actuator's heartbeat and
counter watchdogs (``actuator.heartbeat_timeout``, ``counter_timeout`` of the simulation file;
50 and 100 ms by default) trip it as on the leg rig, and link faults
(:mod:`rigdaq.sim.faults`) act on the frames it sends. Each setpoint frame applies from its own
timestamp on (a frame stamped later than the last sample of a step waits for the next step), so
a controller may send a whole block of setpoints, one per sample, before stepping the block;
a frame without a timestamp (0) applies at the next sample. The reference cell saturates at
``reference_full_scale`` (its ``overload`` bit set), as a real amplifier clips.
"""

from __future__ import annotations

import collections
import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config.truth import ActuatorTruth, CalSimTruth
from rigdaq.errors import ConfigError
from rigdaq.loadcell.bridge import ratio_from_strain
from rigdaq.sim.actuator import Servo, Setpoint
from rigdaq.sim.clock import ClockedRig
from rigdaq.sim.faults import Fault, FaultInjector

_EPS = 1e-9  # [s] sample times are k / rate: keep "stamped at this sample" from rounding away


@dataclass(frozen=True)
class CalTruthBlock:
    """Truth of the samples one :meth:`CalibrationRigSim.step` produced."""

    sample: NDArray[np.int64]
    force: NDArray[np.float64]  # true force in the chain [N]
    offset: NDArray[np.float64]  # residual-stress offset of the cell [N]
    cycles: int  # load cycles completed so far


class CalibrationRigSim(ClockedRig):
    """One cell under calibration on a python-can bus, on the shared sample clock
    (:class:`~rigdaq.sim.clock.ClockedRig`: stepped or real time, fault schedule; see the
    module docstring).

    ``fault`` is None, ``"disconnected"`` (bridge output flat at its zero) or ``"reversed"``
    (bridge wired with reversed polarity); ``faults`` the link faults of its frames.
    """

    MESSAGES = ("CAL_AMP", "REF_CELL", "ACTUATOR_FB")
    what = "calibration rig"
    thread_name = "rigdaq-calibration-rig"

    def __init__(
        self,
        truth: CalSimTruth,
        cell: str,
        bus: can.BusABC,
        dbc: str | Path,
        sample_rate: float = 500.0,
        *,
        fault: str | None = None,
        start_time: float | None = None,
        faults: Iterable[Fault] = (),
        block_period: float = 0.01,
    ) -> None:
        if cell not in truth.cells:
            raise ConfigError("calibration simulation", f"cells.{cell}", None, "a simulated cell")
        if fault not in (None, "disconnected", "reversed"):
            raise ValueError(f"fault {fault!r} unknown; valid: disconnected, reversed")
        super().__init__(bus, sample_rate, start_time, block_period)
        self.truth, self.cell, self.fault = truth, cell, fault
        self.youngs_modulus, self.area = truth.cells[cell]
        self.cycles = 0
        self._loaded = False
        self._ever_loaded = False
        self._pending: collections.deque[tuple[float, Setpoint]] = collections.deque()
        self._rng = np.random.default_rng([truth.seed, sum(map(ord, cell))])
        decoder = BlockDecoder(dbc)
        self.encoder = BlockEncoder(decoder.db)
        self._decoder = decoder
        self._setpoint_id = decoder.message("FORCE_SETPOINT").frame_id
        act = ActuatorTruth(
            time_constant=truth.time_constant,
            rate_limit=truth.rate_limit,
            stroke=(-1e6, 1e6),
            heartbeat_timeout=truth.heartbeat_timeout,
            counter_timeout=truth.counter_timeout,
            force_noise=0.0,
        )
        self.servo = Servo(act, self.sample_rate)
        names = {decoder.message(m).frame_id: m for m in self.MESSAGES}
        self.faults = FaultInjector(faults, names=names, seed=truth.seed + 1)

    @property
    def offset(self) -> float:
        """Residual-stress offset [N]: none on a virgin cell, then fading with load cycles."""
        if not self._ever_loaded:
            return 0.0
        t = self.truth
        return t.offset_initial * math.exp(-self.cycles / t.offset_decay_cycles)

    def _take_setpoints(self) -> None:
        """Move every FORCE_SETPOINT frame waiting on the bus into the pending queue."""
        msgs = []
        while (msg := self.bus.recv(0.0)) is not None:
            if msg.arbitration_id == self._setpoint_id and not msg.is_error_frame:
                msgs.append(msg)
        if not msgs:
            return
        block = Frames.from_messages(msgs)
        rows = np.arange(len(block))
        v = self._decoder.decode_rows("FORCE_SETPOINT", block, rows)
        new = [
            (float(t), Setpoint(float(f), int(c), int(h), int(m)))
            for t, f, c, h, m in zip(
                block.timestamp,
                v["force_cmd"],
                v["counter"],
                v["heartbeat"],
                v["mode"],
                strict=True,
            )
        ]
        self._pending.extend(new)
        if any(a[0] > b[0] for a, b in itertools.pairwise(self._pending)):
            self._pending = collections.deque(sorted(self._pending, key=lambda p: p[0]))

    def _apply_due(self, t: float) -> None:
        """Give the servo every pending setpoint stamped at or before ``t`` [s]."""
        pending = self._pending
        while pending and pending[0][0] <= t + _EPS:
            _, sp = pending.popleft()
            self.servo.receive(sp, t)

    def _count_cycle(self, f: float) -> None:
        thr = self.truth.cycle_threshold
        if abs(f) > thr:
            self._loaded = self._ever_loaded = True
        elif self._loaded and abs(f) < 0.2 * thr:
            self._loaded = False
            self.cycles += 1

    def step(self, n: int = 1) -> CalTruthBlock:
        """Advance ``n`` samples as fast as possible and send their frames."""
        self._stepped()
        return self._advance(n)

    def _advance_due(self, n: int) -> CalTruthBlock:
        return self._advance(n)

    def _advance(self, n: int) -> CalTruthBlock:
        with self._lock:
            k = self.sample + np.arange(n, dtype=np.int64)
            ts = self.start_time + k / self.sample_rate
            force = np.empty(n)
            offset = np.empty(n)
            bits = np.empty((n, 3), dtype=np.int64)
            self._take_setpoints()
            for i, t in enumerate(ts):
                self._apply_due(float(t))
                force[i] = self.servo.step(float(t))
                bits[i] = self.servo.bits
                self._count_cycle(force[i])
                offset[i] = self.offset
            self._send(k, ts, force, offset, bits)
            self.sample += n
            return CalTruthBlock(k, force, offset, self.cycles)

    def close(self) -> None:
        """Stop real time and shut the bus down (the real-time rig owns it; idempotent)."""
        try:
            self.stop()
        finally:
            self.bus.shutdown()

    def _send(
        self,
        k: NDArray[np.int64],
        ts: NDArray[np.float64],
        force: NDArray,
        offset: NDArray,
        bits: NDArray[np.int64],
    ) -> None:
        tr = self.truth
        strain = (force + offset) / (self.youngs_modulus * self.area)
        ratio = ratio_from_strain(strain, tr.gauge_factor, tr.poisson, bridge=tr.bridge)  # type: ignore[arg-type]
        ratio = ratio + self._rng.normal(0.0, tr.bridge_noise, ratio.shape)
        if self.fault == "disconnected":
            ratio = np.zeros_like(ratio)
        elif self.fault == "reversed":
            ratio = -ratio
        ref = force + self._rng.normal(0.0, tr.reference_noise, force.shape)
        fs = tr.reference_full_scale
        overload = (np.abs(ref) >= fs).astype(np.int64)
        ref = np.clip(ref, -fs, fs)
        counter = k % 4096
        frames = [
            self.encoder.encode_frames(
                "CAL_AMP", {"ch_a": ratio, "counter": counter}, timestamps=ts, saturate=True
            ),
            self.encoder.encode_frames(
                "REF_CELL",
                {"force": ref, "counter": counter, "overload": overload},
                timestamps=ts,
                saturate=True,
            ),
            self.encoder.encode_frames(
                "ACTUATOR_FB",
                {
                    "displacement": force / 2e8,
                    "force": ref,
                    "counter": counter,
                    "ready": bits[:, 0],
                    "interlock": bits[:, 1],
                    "tripped": bits[:, 2],
                },
                timestamps=ts,
                saturate=True,
            ),
        ]
        for sample, t, row in zip(k, ts, zip(*frames, strict=True), strict=True):
            for msg in self.faults.apply(int(sample), list(row), float(t)):
                self._send_one(msg)
