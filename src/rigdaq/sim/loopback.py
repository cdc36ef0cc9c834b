"""Stepped closed loop for tests and scripts: lockstep setpoints, a stepped rig, an acquisition.

In stepped mode nothing runs on a clock, so the pieces that are threads in real time are driven
here in lockstep, deterministically: :class:`LockstepSetpoints` sends one SETPOINT frame (new
counter, new heartbeat) every ``every`` samples and steps the rig in between;
:func:`collect` waits until an acquisition has received every frame the rig sent and polls it.
:class:`SimLoop` puts the three together for a rig file. Works on any python-can interface
(``virtual`` in-process, ``socketcan`` on vcan0).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import can

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.health import BusHealth
from rigdaq.bus.open import discard_received, open_bus, receive_nothing
from rigdaq.bus.pipeline import converter_for
from rigdaq.bus.setpoint import Setpoint, SetpointCodec, next_setpoint
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.can import BusConfig, on_channel
from rigdaq.config.truth import SimTruth, load_truth
from rigdaq.errors import BusError, ConfigError
from rigdaq.sim.actuator import HOLD, RUN
from rigdaq.sim.faults import Fault
from rigdaq.sim.rig import TruthBlock, VirtualRig
from rigdaq.sim.twins import amplifier_twin

if TYPE_CHECKING:
    from rigdaq.config.rig import Rig


class LockstepSetpoints:
    """SETPOINT frames sent in lockstep with a stepped rig.

    Parameters
    ----------
    bus : can.BusABC
        The bus to send on (not the rig's own bus instance: a bus does not hear itself).
        With ``send_only`` (default) it is told to receive nothing, or drained after each
        frame: every bus on a channel gets every frame, and one never read piles them up.
    encoder : BlockEncoder
        Encoder of the rig's DBC.
    rig : VirtualRig
        The rig to step.
    every : int
        Samples per setpoint; keep ``every / sample_rate`` well under the 50 ms heartbeat
        timeout (default 10 samples = 20 ms at 500 Hz).
    message : str
        The DBC's setpoint message.
    send_only : bool
        Nobody reads ``bus``: what it receives is not kept (``discarded_frames`` counts it).
    """

    def __init__(
        self,
        bus: can.BusABC,
        encoder: BlockEncoder,
        rig: VirtualRig,
        every: int = 10,
        message: str = "SETPOINT",
        *,
        send_only: bool = True,
    ) -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1 sample, got {every}")
        self.bus, self.encoder, self.rig, self.every = bus, encoder, rig, every
        self.discarded_frames = 0
        self._discard = send_only and not receive_nothing(bus)
        self.message = message
        self.codec = SetpointCodec(encoder, message)
        self.frame_id = self.codec.layout.frame_id
        self.last = Setpoint(0.0, 0, 0, HOLD)
        self.sent = 0

    def send(
        self,
        value: float,
        mode: int = RUN,
        *,
        advance: bool = True,
        timestamp: float | None = None,
    ) -> can.Message:
        """Send one frame: ``advance`` the counter (a new setpoint) or repeat the last one (stale),
        by the setpoint rules (:func:`rigdaq.bus.setpoint.next_setpoint`).

        ``timestamp`` (default: the rig's current simulated time) stamps the frame; the sent
        message is returned (for recording it as ``tx``).
        """
        self.last = next_setpoint(self.last, value if advance else None, mode)
        if timestamp is None:
            timestamp = self.rig.start_time + self.rig.sample / self.rig.sample_rate
        msg = self.codec.frame(*self.last, timestamp=timestamp)
        self.bus.send(msg)
        self.sent += 1
        if self._discard:
            self.discarded_frames += discard_received(self.bus)
        return msg

    def drive(self, values: Iterable[float], mode: int = RUN) -> list[TruthBlock]:
        """Send each value and step the rig ``every`` samples after it; the truth blocks."""
        out = []
        for v in values:
            self.send(float(v), mode)
            out.append(self.rig.step(self.every))
        return out

    def hold(self, samples: int) -> list[TruthBlock]:
        """Keep the heartbeat alive in hold mode for about ``samples`` samples."""
        n = max(1, samples // self.every)
        return self.drive([0.0] * n, mode=HOLD)


def wait_received(
    acq: Acquisition,
    bus: str,
    frames: int,
    timeout: float = 30.0,
    *,
    reopens_seen: int | None = None,
    settle: float = 0.2,
    quiet: float = 0.005,
) -> int:
    """Wait until ``bus`` of ``acq`` has received at least ``frames`` frames in all.

    With ``reopens_seen``: frames sent while the acquisition reopened its bus after a bus-off
    never arrive; once the bus was reopened more often than that and nothing has arrived for
    ``settle`` seconds, return the (smaller) count instead of waiting for them. Where more
    have arrived than ``frames``, wait until none has arrived for ``quiet`` seconds.
    """
    h = acq.health.bus(bus)
    deadline = time.monotonic() + timeout
    last, quiet_since = h.frames, time.monotonic()
    while h.frames < frames:
        now = time.monotonic()
        if now > deadline:
            raise BusError(f"acquisition got {h.frames} of {frames} frames within {timeout} s")
        if h.stopped:
            raise BusError(f"acquisition stopped: {h.stopped}")
        if h.frames != last:
            last, quiet_since = h.frames, now
        elif (
            reopens_seen is not None
            and h.reopen_count > reopens_seen
            and now - quiet_since > settle
        ):
            break
        time.sleep(0.002)
    # more than were sent: other senders' frames (a CANopen node's heartbeat, on its own
    # thread) made the count, and the rig's last frames may still be queued behind them
    return _until_quiet(h, quiet, deadline) if h.frames > frames else h.frames


def _until_quiet(h: BusHealth, quiet: float, deadline: float = math.inf) -> int:
    """Sleep ``quiet`` [s] at a time until none arrived in one (or ``deadline``); the count."""
    n = h.frames
    while time.monotonic() < deadline:
        time.sleep(quiet)
        n, before = h.frames, n
        if n == before:
            break
    return n


def collect(
    acq: Acquisition,
    bus: str,
    expected_frames: int,
    *,
    flush: bool = True,
    timeout: float = 30.0,
    settle: float = 0.02,
) -> SampleBlock:
    """Wait for ``expected_frames`` on ``bus`` (plus a quiet ``settle`` [s]) and poll all.

    The poll is flushed by default, so incomplete trailing samples are emitted too.
    """
    wait_received(acq, bus, expected_frames, timeout)
    _until_quiet(acq.health.bus(bus), settle)
    return acq.poll(flush=flush).samples


class SimLoop:
    """A stepped virtual rig, lockstep setpoints and a live acquisition of a rig file.

    Parameters
    ----------
    rig : Rig
        The rig file (``rigdaq.config.load_rig``); its ``simulation`` truth is simulated
        unless ``truth`` is given.
    interface, channel : str, optional
        Move the rig's bus (e.g. ``"socketcan", "vcan0"``, or a private virtual channel).
    truth : SimTruth, optional
        A different simulation truth (e.g. a cell with another modulus).
    faults : iterable of Fault
        Fault schedule of the rig.
    every : int
        Samples per lockstep setpoint.
    """

    def __init__(
        self,
        rig: Rig,
        *,
        interface: str | None = None,
        channel: str | None = None,
        truth: SimTruth | None = None,
        faults: Iterable[Fault] = (),
        every: int = 10,
        **acquisition: Any,
    ) -> None:
        cfg = self.config = on_channel(rig.can, interface, channel)
        bus_cfg = cfg.bus(cfg.setpoint.bus)
        self.bus_name = bus_cfg.name
        if truth is None:
            if rig.simulation is None:
                raise ConfigError(rig.path, "simulation", None, "a simulation file")
            truth = load_truth(rig.simulation)
        self._buses: list[can.BusABC] = []
        try:
            rig_bus = self._open(bus_cfg, preserve_timestamps=True)
            sp_bus = self._open(bus_cfg)
            self.rig = VirtualRig(
                truth,
                rig_bus,
                dbc=bus_cfg.dbc,
                sample_rate=cfg.sample_rate,
                faults=faults,
                amplifiers=amplifier_twin(rig, cfg),
            )
            # stepped: frames arrive at the machine's pace, not the sample clock's
            acquisition.setdefault("arrival_hints", False)
            self.acquisition = Acquisition(cfg, **acquisition).start()
        except BaseException:
            self.close()
            raise
        self.setpoints = LockstepSetpoints(sp_bus, BlockEncoder(bus_cfg.dbc), self.rig, every)
        self.converter = converter_for(rig)
        self.truth: list[TruthBlock] = []

    def _open(self, bus_cfg: BusConfig, **kwargs: Any) -> can.BusABC:
        bus = open_bus(bus_cfg, **kwargs)
        self._buses.append(bus)
        return bus

    def step(self, n: int) -> TruthBlock:
        """Step the rig ``n`` samples without setpoints."""
        block = self.rig.step(n)
        self.truth.append(block)
        return block

    def drive(self, values: Iterable[float]) -> None:
        """Lockstep setpoints (run mode), ``every`` samples each."""
        self.truth += self.setpoints.drive(values)

    def hold(self, samples: int) -> None:
        """Hold mode with a live heartbeat for about ``samples`` samples."""
        self.truth += self.setpoints.hold(samples)

    def collect(self, timeout: float = 30.0) -> SampleBlock:
        """All samples the acquisition has for what was sent so far (flushed)."""
        expected = self.rig.frames_sent + self.setpoints.sent
        return collect(self.acquisition, self.bus_name, expected, timeout=timeout)

    def all_truth(self) -> TruthBlock:
        """The truth of every sample stepped so far."""
        return TruthBlock.concatenate(self.truth)

    def close(self) -> None:
        """Stop the acquisition and shut the loop's buses down (idempotent)."""
        acq = getattr(self, "acquisition", None)
        if acq is not None:
            acq.stop()
        sim = getattr(self, "rig", None)
        if sim is not None:
            sim.close()
        buses, self._buses = self._buses, []
        for b in buses:
            b.shutdown()

    def __enter__(self) -> SimLoop:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
