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
ACTUATOR_FB frames stamped with simulated time. Each setpoint frame applies from its own
timestamp on (a frame stamped later than the last sample of a step waits for the next step), so
a controller may send a whole block of setpoints, one per sample, before stepping the block;
a frame without a timestamp (0) applies at the next sample. The reference cell saturates at
``reference_full_scale`` (its ``overload`` bit set), as a real amplifier clips.
"""

from __future__ import annotations

import collections
import itertools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.codec import BlockDecoder, BlockEncoder
from rigdaq.bus.frames import Frames
from rigdaq.config._reader import Node, load_yaml
from rigdaq.errors import ConfigError
from rigdaq.loadcell.bridge import ratio_from_strain
from rigdaq.sim.actuator import Servo, Setpoint
from rigdaq.sim.truth import ActuatorTruth

SCHEMA = "calsim/1"
_EPS = 1e-9  # [s] sample times are k / rate: keep "stamped at this sample" from rounding away


@dataclass(frozen=True)
class CalSimTruth:
    """The virtual calibration rig as it really is (see the module docstring)."""

    seed: int
    bridge: str
    gauge_factor: float
    poisson: float
    bridge_noise: float
    reference_noise: float
    reference_full_scale: float  # [N] the reference amplifier clips here (inf: never)
    time_constant: float
    rate_limit: float
    offset_initial: float
    offset_decay_cycles: float
    cycle_threshold: float
    cells: dict[str, tuple[float, float]]  # cell -> (E [Pa], A [m^2])


def load_calsim(path: str | Path) -> CalSimTruth:
    """Read ``rigs/sim/calibration.sim.yaml``."""
    p = Path(path)
    n = Node(p, load_yaml(p))
    n.only("rigdaq", "seed", "bridge", "reference", "actuator", "residual_offset", "cells")
    if n.raw("rigdaq") != SCHEMA:
        raise n.error("rigdaq", f"the schema tag {SCHEMA!r}")
    b, r, a, o = (
        n.node("bridge"),
        n.node("reference"),
        n.node("actuator"),
        n.node("residual_offset"),
    )
    b.only("type", "gauge_factor", "poisson", "noise")
    r.only("noise", "full_scale")
    a.only("time_constant", "rate_limit")
    o.only("initial", "decay_cycles", "cycle_threshold")
    cells_node = n.node("cells")
    cells = {}
    for name in cells_node.data:
        c = cells_node.node(str(name))
        c.only("youngs_modulus", "area")
        cells[str(name)] = (
            c.quantity("youngs_modulus", "pressure", positive=True),
            c.quantity("area", "area", positive=True),
        )
    return CalSimTruth(
        seed=n.integer("seed"),
        bridge=b.text("type"),
        gauge_factor=b.quantity("gauge_factor", "dimensionless", positive=True),
        poisson=b.quantity("poisson", "dimensionless"),
        bridge_noise=b.quantity("noise", "dimensionless"),
        reference_noise=r.quantity("noise", "force"),
        reference_full_scale=(
            r.quantity("full_scale", "force", positive=True) if r.has("full_scale") else math.inf
        ),
        time_constant=a.quantity("time_constant", "time", positive=True),
        rate_limit=a.quantity("rate_limit", "dimensionless", positive=True),
        offset_initial=o.quantity("initial", "force"),
        offset_decay_cycles=o.quantity("decay_cycles", "dimensionless", positive=True),
        cycle_threshold=o.quantity("cycle_threshold", "force", positive=True),
        cells=cells,
    )


@dataclass(frozen=True)
class CalTruthBlock:
    """Truth of the samples one :meth:`CalibrationRigSim.step` produced."""

    sample: NDArray[np.int64]
    force: NDArray[np.float64]  # true force in the chain [N]
    offset: NDArray[np.float64]  # residual-stress offset of the cell [N]
    cycles: int  # load cycles completed so far


class CalibrationRigSim:
    """One cell under calibration on a python-can bus (stepped; see the module docstring).

    ``fault`` is None, ``"disconnected"`` (bridge output flat at its zero) or ``"reversed"``
    (bridge wired with reversed polarity).
    """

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
    ) -> None:
        if cell not in truth.cells:
            raise ConfigError("calibration simulation", f"cells.{cell}", None, "a simulated cell")
        if fault not in (None, "disconnected", "reversed"):
            raise ValueError(f"fault {fault!r} unknown; valid: disconnected, reversed")
        self.truth, self.cell, self.bus, self.fault = truth, cell, bus, fault
        self.youngs_modulus, self.area = truth.cells[cell]
        self.sample_rate = float(sample_rate)
        self.start_time = time.time() if start_time is None else float(start_time)
        self.sample = 0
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
            force_noise=0.0,
        )
        self.servo = Servo(act, self.sample_rate)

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
        k = self.sample + np.arange(n, dtype=np.int64)
        ts = self.start_time + k / self.sample_rate
        force = np.empty(n)
        offset = np.empty(n)
        self._take_setpoints()
        for i, t in enumerate(ts):
            self._apply_due(float(t))
            force[i] = self.servo.step(float(t))
            self._count_cycle(force[i])
            offset[i] = self.offset
        self._send(k, ts, force, offset)
        self.sample += n
        return CalTruthBlock(k, force, offset, self.cycles)

    def _send(
        self, k: NDArray[np.int64], ts: NDArray[np.float64], force: NDArray, offset: NDArray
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
                {"displacement": force / 2e8, "force": ref, "counter": counter, "ready": 1},
                timestamps=ts,
                saturate=True,
            ),
        ]
        for row in zip(*frames, strict=True):
            for msg in row:
                self.bus.send(msg)
