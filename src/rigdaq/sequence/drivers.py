"""Drivers: the only code that moves the actuator, behind one small interface the runner uses.

:class:`RealtimeDriver` is the hardware path (any rig, and the virtual rig on its own clock);
the stepped virtual driver (as fast as possible) is :class:`rigdaq.sim.drivers.SteppedDriver`.
This module imports no simulator code: a virtual rig is handed in as a :class:`rigdaq.devices.Twin`
by the edge that chose it (:func:`rigdaq.sim.drivers.realtime_driver`).

``advance(setpoints, mode)`` commands one value per sample period; ``poll()`` returns what the
acquisition has received since (raw frames per bus and aligned samples); ``commanded(samples)``
gives the setpoint that was in force at each sample (for the tracking-error limit);
``sent()`` the frames sent since the last call (recorded as ``tx``); ``health()`` the link
health so far (a ``LinkHealth.snapshot()``: counts of lost and incomplete samples, bus-offs,
CANopen node faults), so the runner never reaches past its driver.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any, Protocol

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.acquire import AcquiredBlock, Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.sender import SetpointProcess, open_sender
from rigdaq.bus.setpoint import MODE_HOLD as HOLD
from rigdaq.bus.setpoint import MODE_RUN as RUN
from rigdaq.bus.setpoint import Mode
from rigdaq.config.can import CanConfig
from rigdaq.config.rig import Rig
from rigdaq.devices import Twin
from rigdaq.errors import BusError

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
    def health(self) -> dict[str, Any]: ...
    def close(self) -> None: ...


def private_channel(config: CanConfig, interface: str | None, channel: str | None) -> CanConfig:
    """The CAN section moved to another interface/channel (tests, vcan0, parallel runs)."""
    if interface is None and channel is None:
        return config
    first = config.bus(config.setpoint.bus)
    iface, chan = interface or first.interface, channel or first.channel
    return replace(
        config, buses=tuple(replace(b, interface=iface, channel=chan) for b in config.buses)
    )


class RealtimeDriver:
    """Real time: the setpoint sender at its rate and the acquisition, against hardware or
    against a ``twin`` (the rig's devices hosted by rigdaq, e.g. the virtual rig on its own
    sample clock, started first and closed last).

    The sender is a process of its own fed through shared memory
    (:class:`rigdaq.bus.sender.SetpointProcess`), so no GIL holder in this process can delay a
    frame; the bus must therefore reach other processes (not python-can's ``virtual``).
    ``advance`` queues values with their mode and returns as the sender consumes them: the
    runner is paced by the sender, never the other way round. Only the runner's values advance
    the counter: at most ``buffer`` seconds of them ever wait, so when the runner stalls the
    counter freezes within ``buffer`` while the heartbeat goes on, and an actuator in run mode
    trips on its counter watchdog. Every frame sent is returned by :meth:`sent` (recorded as
    ``tx``). :meth:`close` sends hold frames before the sender stops, so the link ends in hold,
    not in a heartbeat trip.
    """

    def __init__(
        self,
        rig: Rig,
        *,
        twin: Twin | None = None,
        interface: str | None = None,
        channel: str | None = None,
        buffer: float = 0.08,
        link_timeout: float = LINK_TIMEOUT,
    ) -> None:
        self.config = private_channel(rig.can, interface, channel)
        # a slow rig (a low sample rate) is silent for longer between samples
        self.link_timeout = max(link_timeout, 25.0 / self.config.sample_rate)
        self.start_timeout = max(START_TIMEOUT, 60.0 / self.config.sample_rate)
        self._heard = time.monotonic()
        self._started = False
        self.rate = self.config.setpoint.rate
        self._last = 0.0
        self._history: list[tuple[float, float]] = []
        self.twin = twin
        self.sender: SetpointProcess | None = None
        self.acquisition: Acquisition | None = None
        try:
            self.sender = open_sender(self.config, buffer, source=rig.path)
            if twin is not None:
                twin.start()
            self.acquisition = Acquisition(self.config, horizon=horizon(self.config)).start()
            self.sender.start()
            self._heard = time.monotonic()  # the first sample's timeout runs from here
        except BaseException:
            self.close()
            raise
        self.columns = self.acquisition.columns

    def _sender(self) -> SetpointProcess:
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
        now = time.monotonic()  # silence is measured to the poll
        got = acq.poll()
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

    def health(self) -> dict[str, Any]:
        """The acquisition's link health so far (empty once it is closed)."""
        acq = self.acquisition
        return {} if acq is None else acq.health.snapshot()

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
        for part in (self.sender, self.acquisition):
            if part is not None:
                part.stop()
        if self.twin is not None:
            self.twin.close()
