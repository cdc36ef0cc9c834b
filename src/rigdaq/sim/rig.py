"""The virtual rig: actuator, spring, hangers, both 6clcs and their amplifiers, on a python-can bus.

:class:`VirtualRig` sits on any python-can bus like the hardware of docs/bus.md: it reads SETPOINT
frames and sends, every tick of the shared sample clock, one ACTUATOR_FB frame and the three
BRIDGE frames of each 6clc amplifier, all with the same 12-bit counter. Per sample:

1. SETPOINT frames received since the last sample go to the servo (:mod:`rigdaq.sim.actuator`);
2. the servo moves (lag, rate limit, watchdogs) to the displacement x;
3. the spring (:mod:`rigdaq.sim.plant`, EPLS) gives the spring force Fs(x);
4. the hangers (:mod:`rigdaq.sim.hangers`, Eq 4.1-4.6) split Fs onto the two 6clcs;
5. each 6clc (:mod:`rigdaq.sim.sixclc`, Eq A.6) gives six cell forces, strains from the cells'
   true moduli and areas, and bridge ratios with offsets and noise;
6. the frames are encoded from the DBC, pass the fault injector (:mod:`rigdaq.sim.faults`) and
   are sent.

Two modes. **Stepped** (:meth:`VirtualRig.step`): advance n sample periods as fast as possible,
deterministic, with frame timestamps on the simulated clock (kept by a virtual bus opened with
``preserve_timestamps=True``); the tests use it. **Real time** (:meth:`VirtualRig.start`): a
thread runs the sample clock at the sample rate (:mod:`rigdaq.sim.clock`, the clock and fault
scheduler the calibration rig shares); the demo and the monitor use it. Each step returns (and
real time keeps the latest of) :class:`TruthBlock`, the simulation's own values.

In real time an amplifier twin (:mod:`rigdaq.sim.twins`) decides how samples leave: blocks of
``block_period`` (counter framing, or a SYNC of the twin's own ahead of each sample), one
sample at a time on the rig's clock (counter-less frames placed by timestamp: ``paced``; each
stamped with its sample's time, which a bus opened with ``preserve_timestamps`` keeps: the
in-process virtual bus, a wire without latency; a real bus stamps it on arrival; simulated one
period ahead and sent at its slot, a sample more than half a period late counted in
``late_blocks``), or one sample per SYNC frame of another node (rigdaq's ``produce_sync``:
``released_by``), the actuator's clock running on without sending while no SYNC comes.
``clock_drift`` [ppm] makes the rig's clock run slow (positive) or fast against the nominal
sample rate, as a device's crystal does.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.config.truth import SimTruth, load_truth
from rigdaq.errors import ConfigError
from rigdaq.sim.actuator import ActuatorNode, Servo
from rigdaq.sim.amplifier import FRONT_MESSAGES, REAR_MESSAGES, BridgeAmplifier
from rigdaq.sim.canopen_node import CanopenAmplifiers
from rigdaq.sim.clock import ClockedRig
from rigdaq.sim.faults import Fault, FaultInjector
from rigdaq.sim.hangers import HangerContacts
from rigdaq.sim.plant import LeafSpringPlant
from rigdaq.sim.sixclc import SixClcReading, SixClcSim
from rigdaq.sim.twins import AmplifierTwin, amplifier_twin

if TYPE_CHECKING:
    from rigdaq.config.rig import Rig

DEFAULT_DBC = Path(__file__).resolve().parents[3] / "rigs" / "rigdaq.dbc"


@dataclass(frozen=True)
class TruthBlock:
    """The simulation's own values for a block of n samples (what an ideal acquisition sees).

    ``sample`` the sample numbers, ``time`` [s] on the simulated clock, ``displacement`` [m] and
    ``spring_force`` [N] true, ``measured_displacement`` / ``measured_force`` as sent in
    ACTUATOR_FB (transducer noise included), ``tripped`` the servo's trip bit, ``front`` /
    ``rear`` the hanger forces (n, 3) applied to each 6clc and ``front_cells`` / ``rear_cells``
    their readings (cell forces, six-component loads, ratios).
    """

    sample: NDArray[np.int64]
    time: NDArray[np.float64]
    displacement: NDArray[np.float64]
    spring_force: NDArray[np.float64]
    measured_displacement: NDArray[np.float64]
    measured_force: NDArray[np.float64]
    tripped: NDArray[np.bool_]
    front: NDArray[np.float64]
    rear: NDArray[np.float64]
    front_cells: SixClcReading
    rear_cells: SixClcReading

    def __len__(self) -> int:
        return int(self.sample.shape[0])

    @classmethod
    def concatenate(cls, blocks: Sequence[TruthBlock]) -> TruthBlock:
        """Join blocks in order (at least one)."""
        if not blocks:
            raise ValueError("concatenate needs at least one truth block")
        values: dict[str, Any] = {}
        for f in fields(cls):
            parts = [getattr(b, f.name) for b in blocks]
            if isinstance(parts[0], SixClcReading):
                values[f.name] = SixClcReading.concatenate(parts)
            else:
                values[f.name] = np.concatenate(parts)
        return cls(**values)


class VirtualRig(ClockedRig):
    """The simulated rig on a python-can bus, on the shared sample clock
    (:class:`~rigdaq.sim.clock.ClockedRig`: stepped or real time, fault schedule; see the
    module docstring).

    Parameters
    ----------
    truth : SimTruth or path
        The simulation truth (:func:`rigdaq.config.truth.load_truth`).
    bus : can.BusABC
        The bus the rig's devices sit on; for stepped mode on ``virtual`` open it with
        ``preserve_timestamps=True`` so frames carry the simulated time. The rig does not shut a
        bus it was given down (:meth:`close` does if ``own_bus``).
    dbc : str or Path
        The DBC of the frames (default ``rigs/rigdaq.dbc``).
    sample_rate : float
        The shared sample clock [Hz] (rig file ``can.sample_rate``).
    faults : iterable of Fault
        Fault schedule (more with :meth:`inject`).
    start_time : float, optional
        Simulated time [s, epoch] of sample 0 (default: now).
    keep : int
        Truth blocks kept in :attr:`history` (real-time mode's record).
    own_bus : bool
        Shut the bus down in :meth:`close`.
    block_period : float
        Real-time mode computes and sends the samples of this period [s] together (default
        10 ms: five samples at 500 Hz), since encoding costs per block more than per sample.
        Setpoints are still taken sample by sample; the watchdogs' 50 ms is far longer.
    amplifiers : AmplifierTwin, optional
        The amplifier twin of a rig whose cells are not on the default BRIDGE frames
        (:mod:`rigdaq.sim.twins`, :mod:`rigdaq.sim.canopen_node`; :meth:`from_rig` chooses it
        from the rig file); :meth:`close` closes a CANopen twin.
    clock_drift : float
        [ppm] the rig's sample period against ``1 / sample_rate`` (positive: a slow clock).
    """

    what = "virtual rig"
    thread_name = "rigdaq-virtual-rig"

    def __init__(
        self,
        truth: SimTruth | str | Path,
        bus: can.BusABC,
        *,
        dbc: str | Path = DEFAULT_DBC,
        sample_rate: float = 500.0,
        faults: Iterable[Fault] = (),
        start_time: float | None = None,
        keep: int = 2048,
        own_bus: bool = False,
        block_period: float = 0.01,
        amplifiers: AmplifierTwin | None = None,
        clock_drift: float = 0.0,
    ) -> None:
        super().__init__(bus, sample_rate, start_time, block_period, clock_drift)
        self.truth = truth if isinstance(truth, SimTruth) else load_truth(truth)
        self._clock_rate = 1.0 / self.period
        self._own_bus = own_bus
        self._rng = np.random.default_rng(self.truth.seed)
        decoder = BlockDecoder(dbc)
        self.actuator = ActuatorNode(decoder)
        self.servo = Servo(self.truth.actuator, self.sample_rate)
        self.plant = LeafSpringPlant(self.truth.spring)
        self.hangers = HangerContacts(self.truth.suspension)
        self.front = SixClcSim(self.truth.front, self.truth.bridge, self._rng)
        self.rear = SixClcSim(self.truth.rear, self.truth.bridge, self._rng)
        self.amplifiers = amplifiers
        self._release = amplifiers.released_by if amplifiers is not None else frozenset()
        self._paced = amplifiers is not None and amplifiers.paced
        if amplifiers is None:  # the default BRIDGE frames
            try:
                self.front_amp = BridgeAmplifier(decoder, FRONT_MESSAGES)
                self.rear_amp = BridgeAmplifier(decoder, REAR_MESSAGES)
            except KeyError as exc:
                why = "the BRIDGE frames of rigs/rigdaq.dbc, or an amplifier twin (from_rig)"
                raise ConfigError(dbc, "", str(exc), why) from None
        names = {m.frame_id: m.name for m in decoder.layouts.values()}
        if isinstance(amplifiers, CanopenAmplifiers):  # frame faults act on TPDOs too
            names |= amplifiers.messages
        self.faults = FaultInjector(faults, names=names, seed=self.truth.seed + 1)
        self.history: collections.deque[TruthBlock] = collections.deque(maxlen=keep)
        self._ahead: list[list[can.Message]] = []  # the paced sample simulated ahead
        self._pending: can.Message | None = None

    @classmethod
    def from_rig(
        cls, rig: Rig, bus: can.BusABC | None = None, *, faults: Iterable[Fault] = ()
    ) -> VirtualRig:
        """The virtual twin of a rig file: its ``simulation:`` truth on the setpoint's bus.

        Without ``bus`` the rig file's bus is opened (``preserve_timestamps=True``; the rig
        then owns and closes it).
        """
        if rig.simulation is None:
            raise ConfigError(rig.path, "simulation", None, "a simulation file for --virtual")
        cfg = rig.can.bus(rig.can.setpoint.bus)
        own = bus is None
        if bus is None:
            from rigdaq.bus.open import open_bus

            bus = open_bus(cfg, preserve_timestamps=True)
        return cls(
            load_truth(rig.simulation),
            bus,
            dbc=cfg.dbc,
            sample_rate=rig.can.sample_rate,
            faults=faults,
            own_bus=own,
            amplifiers=amplifier_twin(rig),
        )

    def step(self, n: int = 1) -> TruthBlock:
        """Advance ``n`` sample periods as fast as possible (stepped mode); their truth."""
        self._stepped()
        if self._release:
            raise ConfigError(
                "rig",
                "can.buses.*.produce_sync",
                sorted(self._release),
                "a rig in real time (--realtime, rigdaq emulate): its amplifiers answer "
                "rigdaq's SYNC frames as they come, which a stepped rig cannot",
            )
        return self._advance(n, simulated_time=True)

    def _advance(
        self, n: int, simulated_time: bool, *, send: bool = True, hold: bool = False
    ) -> TruthBlock:
        """Simulate ``n`` samples and send their frames (``hold``: keep them in ``_ahead``
        for the paced clock to send at their slot)."""
        if n < 1:
            raise ValueError(f"step needs n >= 1 samples, got {n}")
        with self._lock:
            k = self.sample + np.arange(n, dtype=np.int64)
            t = self.start_time + k / self._clock_rate
            x, bits = self._move(t, by_time=not simulated_time)
            block = self._simulate(k, t, x, bits)
            if send:  # paced frames carry their sample's time on the rig's clock
                frames = self._frames(block, bits, t if simulated_time or self._paced else None)
                if hold:
                    self._ahead = frames
                else:
                    self._send_all(frames)
            self.sample += n
            self.history.append(block)
            return block

    def _move(
        self, t: NDArray[np.float64], by_time: bool
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        x = np.empty(t.size)
        bits = np.empty((t.size, 3), dtype=np.int64)
        for i, ti in enumerate(t):
            self._receive(float(ti), by_time)
            x[i] = self.servo.step(float(ti))
            bits[i] = self.servo.bits
        return x, bits

    def _receive(self, t: float, by_time: bool) -> None:
        """Give the servo the SETPOINT frames of sample time ``t``.

        In real time a block may be computed late (a busy CPU); frames are then handed to the
        sample they arrived in, by their receive timestamp, so a late block does not look like
        a heartbeat gap. Stepped mode takes every frame waiting.
        """
        while True:
            msg, self._pending = self._pending or self.bus.recv(0.0), None
            if msg is None:
                return
            if (msg.timestamp > t and by_time) or self._releases(msg):
                self._pending = msg
                return
            if self.actuator.is_setpoint(msg):
                self.servo.receive(self.actuator.decode(msg), t)

    def _releases(self, msg: can.Message) -> bool:
        """``msg`` is a SYNC frame of another node that releases the next sample."""
        return bool(self._release) and (msg.arbitration_id, msg.is_extended_id) in self._release

    def _simulate(
        self,
        k: NDArray[np.int64],
        t: NDArray[np.float64],
        x: NDArray[np.float64],
        bits: NDArray[np.int64],
    ) -> TruthBlock:
        force = self.plant.advance(x)
        hangers = self.hangers.loads(force, x)
        a = self.truth.actuator
        return TruthBlock(
            sample=k,
            time=t,
            displacement=x,
            spring_force=force,
            measured_displacement=x + self._rng.normal(0.0, a.displacement_noise, x.shape),
            measured_force=force + self._rng.normal(0.0, a.force_noise, x.shape),
            tripped=bits[:, 2].astype(bool),
            front=hangers.front,
            rear=hangers.rear,
            front_cells=self.front.read(hangers.front),
            rear_cells=self.rear.read(hangers.rear),
        )

    def _frames(
        self, b: TruthBlock, bits: NDArray[np.int64], t: NDArray[np.float64] | None
    ) -> list[list[can.Message]]:
        """Each sample's frames as sent, faults applied: the twin's SYNC frames, the
        actuator's, the twin's rest (or the default BRIDGE frames)."""
        fb = self.actuator.frames(b.sample, b.measured_displacement, b.measured_force, bits, t)
        if self.amplifiers is not None:
            amps = self._twin_frames(b, t)
            lead = self.amplifiers.lead
            devices = [[*amps[i][:lead], fb[i], *amps[i][lead:]] for i in range(len(b))]
        else:
            front = self.front_amp.frames(
                b.sample, b.front_cells.ratios, b.front_cells.overload, timestamps=t
            )
            rear = self.rear_amp.frames(
                b.sample, b.rear_cells.ratios, b.rear_cells.overload, timestamps=t
            )
            devices = [[fb[i], *front[i], *rear[i]] for i in range(len(b))]
        out = []
        for i, frames in enumerate(devices):
            stamp = time.time() if t is None else float(t[i])
            sent = self.faults.apply(int(b.sample[i]), frames, stamp)
            if t is None:
                for msg in sent:
                    msg.timestamp = stamp
            out.append(sent)
        return out

    def _send_all(self, samples: list[list[can.Message]]) -> None:
        for frames in samples:
            for msg in frames:
                self._send_one(msg)

    def _twin_frames(self, b: TruthBlock, t: NDArray[np.float64] | None) -> list[list[can.Message]]:
        twin = self.amplifiers
        if twin is None:
            return []
        ratios = np.hstack([b.front_cells.ratios, b.rear_cells.ratios])
        forces = np.hstack([b.front_cells.cell_forces, b.rear_cells.cell_forces])
        return twin.frames(b.sample, ratios, forces, t)

    def _warm_up(self) -> None:
        # the compiled EPLS kernels load on their first call (0.4-1 s on a busy machine): take
        # that on a throwaway spring before the clock starts, or the rig falls silent for it
        LeafSpringPlant(self.truth.spring).advance(np.array([0.0, -1e-3, 0.0]))

    def _realtime(self) -> None:
        if self._release:
            self._run_on_sync()
        elif self._paced:
            self._run_paced()
        else:
            self._run_blocks(whole=True)

    def _advance_due(self, n: int) -> TruthBlock:
        return self._advance(n, simulated_time=False)

    def _run_paced(self) -> None:
        """Real time for counter-less frames placed by their timestamp (``paced``): each
        sample is simulated one period ahead and its frames leave at its slot, so when they
        leave is the sample clock's, not how long simulating took (0.9 ms on a desktop and
        50-75 times that in a VM, against the half period within which such a frame must
        arrive). The servo takes the setpoints received up to the slot before: one sample of
        latency, as an amplifier's conversion has. A sample sent more than half a period after
        its slot counts in ``late_blocks``: a receiver places it on the next sample."""
        dt = self.period
        self.start_time = time.time() - self.sample * dt
        self._advance(1, simulated_time=False, hold=True)
        t0 = time.monotonic() - (self.sample - 1) * dt  # the clock starts when it is ready
        while not self._stop.is_set():
            slot = t0 + (self.sample - 1) * dt
            wait = slot - time.monotonic()
            if wait > 0 and self._stop.wait(wait):
                break
            self._send_ahead()
            if time.monotonic() - slot > dt / 2:
                self.late_blocks += 1
            self._advance(1, simulated_time=False, hold=True)
        # stopped: the sample simulated ahead leaves at its slot too (at most one period)
        time.sleep(max(0.0, t0 + (self.sample - 1) * dt - time.monotonic()))
        self._send_ahead()

    def _send_ahead(self) -> None:
        """Send the paced sample simulated ahead (``_advance(..., hold=True)``)."""
        with self._lock:
            self._send_all(self._ahead)
            self._ahead = []

    def _run_on_sync(self) -> None:
        """Real time on another node's SYNC: one sample sent per SYNC frame as it arrives;
        while none comes (for two periods), the actuator's clock runs on and nothing is sent."""
        dt = self.period
        while self.bus.recv(0.0) is not None:
            pass  # what came before the device was on (its clock warming up) is not seen
        last = time.monotonic()
        while not self._stop.is_set():
            msg, self._pending = self._pending or self.bus.recv(dt), None
            now = time.monotonic()
            if msg is not None and self._releases(msg):
                self.start_time = time.time() - self.sample * dt
                self._advance(1, simulated_time=False)
                last = now
                continue
            if msg is not None and self.actuator.is_setpoint(msg):
                with self._lock:
                    t = self.start_time + self.sample * dt
                    self.servo.receive(self.actuator.decode(msg), t)
            silent = int((now - last) / dt) - 1
            if silent >= 1:  # the silent samples end now
                self.start_time = time.time() - (self.sample + silent - 1) * dt
                self._advance(silent, simulated_time=False, send=False)
                last += silent * dt

    def close(self) -> None:
        """Stop real time, close a CANopen twin and, if the rig owns its bus, shut it down
        (idempotent)."""
        try:
            self.stop()
        finally:
            if isinstance(self.amplifiers, CanopenAmplifiers):
                self.amplifiers.close()
            if self._own_bus:
                self._own_bus = False
                self.bus.shutdown()

    def __enter__(self) -> VirtualRig:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
