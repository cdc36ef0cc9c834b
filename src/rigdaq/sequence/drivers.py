"""Drivers: the only code that moves the actuator. Stepped (virtual, as fast as possible) or
real time (any rig, virtual or hardware), behind one small interface the runner uses.

``advance(setpoints, mode)`` commands one value per sample period; ``poll()`` returns what the
acquisition has received since (raw frames per bus and aligned samples); ``commanded(samples)``
gives the setpoint that was in force at each sample (for the tracking-error limit);
``sent()`` the frames sent since the last call (recorded as ``tx``).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Protocol

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.acquire import AcquiredBlock, Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.open import open_bus
from rigdaq.bus.sender import Sender, open_sender
from rigdaq.bus.setpoint import MODE_HOLD as HOLD
from rigdaq.bus.setpoint import MODE_RUN as RUN
from rigdaq.bus.setpoint import Mode
from rigdaq.config.can import CanConfig
from rigdaq.config.rig import Rig
from rigdaq.errors import BusError, ConfigError
from rigdaq.sim.faults import Fault
from rigdaq.sim.loopback import SimLoop, on_channel, wait_received
from rigdaq.sim.rig import VirtualRig, amplifier_twin
from rigdaq.sim.truth import SimTruth, load_truth

HOLD_FRAMES = 5
"""Hold frames sent when a real-time driver closes, before the stream stops."""
LINK_TIMEOUT = 0.5
"""[s] without any sample from the rig before a real-time driver reports the link lost."""
HORIZON = 0.128
"""[s] a real-time acquisition waits this long for a missing frame (:func:`horizon`)."""
START_TIMEOUT = 3.0
"""[s] for the first sample to arrive (the aligner releases its first block after ~0.6 s)."""


def horizon(config: CanConfig) -> int:
    """The aligner's horizon as a time, ``HORIZON`` (64 samples at 500 Hz): it holds the
    first sample back this long, which at 100 Hz would otherwise be 0.64 s of a short tare."""
    return max(4, min(64, round(HORIZON * config.sample_rate)))


class Driver(Protocol):
    """What the runner needs from a rig (see the module docstring)."""

    config: CanConfig
    columns: tuple[str, ...]

    def advance(self, setpoints: NDArray[np.float64], mode: int = RUN) -> None: ...
    def poll(self) -> AcquiredBlock: ...
    def commanded(self, block: SampleBlock) -> NDArray[np.float64]: ...
    def sent(self) -> list[can.Message]: ...
    def close(self) -> None: ...


def _truth(rig: Rig, truth: SimTruth | None) -> SimTruth:
    if truth is not None:
        return truth
    if rig.simulation is None:
        raise ConfigError(rig.path, "simulation", None, "a simulation file for --virtual")
    return load_truth(rig.simulation)


def private_channel(config: CanConfig, interface: str | None, channel: str | None) -> CanConfig:
    """The CAN section moved to another interface/channel (tests, vcan0, parallel runs)."""
    if interface is None and channel is None:
        return config
    first = config.bus(config.setpoint.bus)
    return on_channel(config, interface or first.interface, channel or first.channel)


class _History:
    """Commanded value per sample number (a bounded window, for the tracking-error limit)."""

    def __init__(self, size: int = 1 << 16) -> None:
        self.size = size
        self.values = np.zeros(size)
        self.last = -1

    def put(self, first_sample: int, values: NDArray[np.float64]) -> None:
        k = first_sample + np.arange(values.size)
        self.values[k % self.size] = values
        self.last = int(k[-1]) if values.size else self.last

    def get(self, sample: NDArray[np.int64]) -> NDArray[np.float64]:
        s = np.minimum(np.asarray(sample, np.int64), self.last)
        out: NDArray[np.float64] = self.values[s % self.size]
        return out


class SteppedDriver:
    """The virtual rig stepped in lockstep, as fast as the machine allows (deterministic).

    A SETPOINT frame (new counter, new heartbeat) goes out every ``every`` samples carrying the
    command for the end of that interval; the rig is then stepped ``every`` samples
    (:class:`rigdaq.sim.loopback.SimLoop`). The acquisition runs as it would on hardware (its
    own bus instance and receive thread).
    """

    def __init__(
        self,
        rig: Rig,
        *,
        truth: SimTruth | None = None,
        faults: Iterable[Fault] = (),
        interface: str | None = None,
        channel: str | None = None,
        every: int = 10,
    ) -> None:
        self.loop = SimLoop(
            rig, interface=interface, channel=channel, truth=truth, faults=faults, every=every
        )
        self.config = self.loop.config
        self.acquisition = self.loop.acquisition
        self.sim = self.loop.rig
        self.columns = self.acquisition.columns
        self.every = every
        self._sent: list[can.Message] = []
        self._history = _History()
        self._reopens = 0
        self._written_off = 0

    def advance(self, setpoints: NDArray[np.float64], mode: int = RUN) -> None:
        x = np.asarray(setpoints, dtype=float)
        for i in range(0, x.size, self.every):
            part = x[i : i + self.every]
            self._history.put(self.sim.sample, part)
            self._sent.append(self.loop.setpoints.send(float(part[-1]), mode))
            self.sim.step(part.size)

    def poll(self) -> AcquiredBlock:
        """Wait until every frame sent so far has arrived, then poll.

        Frames sent while the acquisition was reopening its bus after a bus-off never arrive
        (the aligner counts them as missing): they are written off, not waited for.
        """
        h = self.acquisition.health.bus(self.loop.bus_name)
        expected = self.sim.frames_sent + self.loop.setpoints.sent - self._written_off
        got = wait_received(
            self.acquisition, self.loop.bus_name, expected, reopens_seen=self._reopens
        )
        self._written_off += max(0, expected - got)
        self._reopens = h.reopen_count
        return self.acquisition.poll()

    def commanded(self, block: SampleBlock) -> NDArray[np.float64]:
        # a stepped servo heads for the end-of-interval command from the interval's start
        return self._history.get(block.sample + self.every - 1)

    def sent(self) -> list[can.Message]:
        out, self._sent = self._sent, []
        return out

    def close(self) -> None:
        self.loop.close()


class RealtimeDriver:
    """Real time: the setpoint sender at its rate, the acquisition, and (``virtual``) the
    virtual rig on its own sample clock. Works the same against hardware (``virtual=False``).

    The sender is a process of its own fed through shared memory
    (:class:`rigdaq.bus.sender.SetpointProcess`), so no GIL holder in this process can delay a
    frame; on python-can's ``virtual`` interface, whose bus exists only in this process, it is
    a thread. ``advance`` queues values with their mode and returns as the sender consumes
    them: the runner is paced by the sender, never the other way round. Only the runner's
    values advance the counter: at most ``buffer`` seconds of them ever wait, so when the runner
    stalls the counter freezes within ``buffer`` while the heartbeat goes on, and an actuator in
    run mode trips on its counter watchdog. Every frame sent is returned by :meth:`sent`
    (recorded as ``tx``). :meth:`close` sends hold frames before the sender stops, so the link
    ends in hold, not in a heartbeat trip.
    """

    def __init__(
        self,
        rig: Rig,
        *,
        virtual: bool,
        truth: SimTruth | None = None,
        faults: Iterable[Fault] = (),
        interface: str | None = None,
        channel: str | None = None,
        buffer: float = 0.08,
        link_timeout: float = LINK_TIMEOUT,
        sender: str = "auto",
    ) -> None:
        self.config = private_channel(rig.can, interface, channel)
        # a slow rig (a low sample rate) is silent for longer between samples
        self.link_timeout = max(link_timeout, 25.0 / self.config.sample_rate)
        self.start_timeout = max(START_TIMEOUT, 60.0 / self.config.sample_rate)
        self._heard = time.monotonic()
        self._started = False
        sp = self.config.setpoint
        self.rate = sp.rate
        self._last = 0.0
        self._history: list[tuple[float, float]] = []
        self.sim: VirtualRig | None = None
        self.sender: Sender | None = None
        self.acquisition: Acquisition | None = None
        in_process = self.config.bus(sp.bus).interface == "virtual"
        if sender not in ("auto", "thread", "process") or (sender == "process" and in_process):
            raise ConfigError(rig.path, "sender", sender, "auto, thread, or process off virtual")
        try:
            if virtual:
                bus_cfg = self.config.bus(sp.bus)
                # the virtual bus keeps the rig's timestamps (its counter-less frames' clock)
                keep = {"preserve_timestamps": True} if bus_cfg.interface == "virtual" else {}
                self.sim = VirtualRig(
                    _truth(rig, truth),
                    open_bus(bus_cfg, **keep),
                    dbc=bus_cfg.dbc,
                    sample_rate=self.config.sample_rate,
                    faults=faults,
                    own_bus=True,
                    amplifiers=amplifier_twin(rig),
                )
                self.sim.start()
            self.acquisition = Acquisition(self.config, horizon=horizon(self.config)).start()
            process = sender == "process" or (sender == "auto" and not in_process)
            self.sender = open_sender(self.config, buffer, process=process).start()
        except BaseException:
            self.close()
            raise
        self.columns = self.acquisition.columns

    def _sender(self) -> Sender:
        sender = self.sender
        if sender is None or not sender.running:
            error = sender.error if sender is not None else None
            raise BusError(f"setpoint sender stopped: {error or 'closed'}")
        return sender

    def advance(self, setpoints: NDArray[np.float64], mode: int = RUN) -> None:
        m = Mode(mode)
        for v in np.asarray(setpoints, dtype=float):
            sender = self._sender()
            while not sender.put(float(v), m):
                time.sleep(sender.period / 2)
                sender = self._sender()
            self._last = float(v)
            self._history.append((time.time() + sender.pending / self.rate, float(v)))
        del self._history[: max(0, len(self._history) - (1 << 16))]

    def poll(self) -> AcquiredBlock:
        """What arrived since the last poll; BusError once the rig has been silent (no
        sample at all) for ``link_timeout`` seconds (``start_timeout`` for the first; both at
        least 25 and 60 sample periods): a rig
        that stopped sending produces no lost or incomplete samples to count, only silence."""
        acq = self.acquisition
        if acq is None:
            raise BusError("acquisition closed")
        if not acq.running:
            stopped = {b: acq.health.bus(b).stopped for b in (c.name for c in self.config.buses)}
            raise BusError(f"acquisition stopped: {stopped}")
        got = acq.poll()
        now = time.monotonic()
        if len(got.samples):
            self._heard, self._started = now, True
            return got
        timeout = self.link_timeout if self._started else self.start_timeout
        if now - self._heard > timeout:
            raise BusError(
                f"no sample from the rig for {now - self._heard:.2f} s (link timeout "
                f"{timeout:g} s): rig or emulator stopped, or the bus is down"
            )
        return got

    def commanded(self, block: SampleBlock) -> NDArray[np.float64]:
        if not self._history:
            return np.zeros(len(block))
        h = np.asarray(self._history)
        out: NDArray[np.float64] = np.interp(block.arrival, h[:, 0], h[:, 1])
        return out

    def sent(self) -> list[can.Message]:
        return [] if self.sender is None else self.sender.take_sent()

    def _hold(self) -> None:
        """End the link in hold: ``HOLD_FRAMES`` hold frames at the last value, after what is
        queued (the actuator is released, not tripped, when they stop)."""
        sender = self.sender
        if sender is None or not sender.running:
            return
        deadline = time.monotonic() + 1.0 + 4 * HOLD_FRAMES * sender.period
        queued = 0
        while queued < HOLD_FRAMES and sender.running and time.monotonic() < deadline:
            if sender.put(self._last, HOLD):
                queued += 1
            else:
                time.sleep(sender.period / 2)
        while sender.pending and sender.running and time.monotonic() < deadline:
            time.sleep(sender.period)
        time.sleep(sender.period)  # the last one goes out

    def close(self) -> None:
        self._hold()
        for part in (self.sender, self.acquisition, self.sim):
            if part is not None:
                part.stop()
        if self.sim is not None:
            self.sim.close()
