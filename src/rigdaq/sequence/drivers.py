"""The real-time driver: the hardware path behind the runner's :class:`rigdaq.devices.Driver`.

:class:`RealtimeDriver` is the hardware path (any rig, and the virtual rig on its own clock);
the stepped virtual driver (as fast as possible) is :class:`rigdaq.sim.drivers.SteppedDriver`.
This module imports no simulator code: a virtual rig is handed in as a :class:`rigdaq.devices.Twin`
by the edge that chose it (:func:`rigdaq.sim.drivers.realtime_driver`).

What a driver does (``advance``, ``poll``, ``commanded``, ``sent``, ``health``, ``close``) is the
:class:`rigdaq.devices.Driver` protocol, beside the devices.
"""

from __future__ import annotations

from typing import Any

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.acquire import AcquiredBlock, Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.link import LINK_TIMEOUT, RealtimeLink
from rigdaq.bus.sender import SetpointProcess
from rigdaq.bus.setpoint import MODE_RUN as RUN
from rigdaq.bus.setpoint import Mode
from rigdaq.config.can import on_channel
from rigdaq.config.rig import Rig
from rigdaq.devices import Twin
from rigdaq.errors import BusError


class RealtimeDriver:
    """Real time: the setpoint sender at its rate and the acquisition, against hardware or
    against a ``twin`` (the rig's devices hosted by rigdaq, e.g. the virtual rig on its own
    sample clock, started first and closed last).

    The link is :class:`rigdaq.bus.link.RealtimeLink` (the one the calibration bench uses too):
    the sender is a process of its own, so the bus must reach other processes (not python-can's
    ``virtual``). ``advance`` queues values with their mode and returns as the sender consumes
    them: the runner is paced by the sender, never the other way round. Only the runner's
    values advance the counter: at most ``buffer`` seconds of them ever wait, so when the
    runner stalls the counter freezes within ``buffer`` while the heartbeat goes on, and an
    actuator in run mode trips on its counter watchdog. Every frame sent is returned by
    :meth:`sent` (recorded as ``tx``). :meth:`close` ends the link in hold (hold frames at the
    last value before the sender stops), not in a heartbeat trip.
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
        self.config = on_channel(rig.can, interface, channel)
        self.rate = self.config.setpoint.rate
        self._history: list[tuple[float, float]] = []
        self.twin = twin
        self.link: RealtimeLink | None = None
        try:
            self.link = RealtimeLink(
                self.config, buffer=buffer, link_timeout=link_timeout, source=rig.path
            )
            if twin is not None:
                twin.start()
            self.link.start()
        except BaseException:
            self.close()
            raise
        self.columns = self.link.columns

    @property
    def sender(self) -> SetpointProcess | None:
        return None if self.link is None else self.link.sender

    @property
    def acquisition(self) -> Acquisition | None:
        return None if self.link is None else self.link.acquisition

    def _link(self) -> RealtimeLink:
        if self.link is None:
            raise BusError("setpoint sender stopped: closed")
        return self.link

    def advance(self, setpoints: NDArray[np.float64], mode: int = RUN) -> None:
        link, m = self._link(), Mode(mode)
        for v in np.asarray(setpoints, dtype=float):
            self._history.append((link.send(float(v), m), float(v)))
        del self._history[: max(0, len(self._history) - (1 << 16))]

    def poll(self) -> AcquiredBlock:
        """What arrived since the last poll; BusError once the rig has been silent (no
        sample at all) for the link's timeout (:meth:`rigdaq.bus.link.RealtimeLink.poll`)."""
        return self._link().poll()

    def commanded(self, block: SampleBlock) -> NDArray[np.float64]:
        if not self._history:
            return np.zeros(len(block))
        h = np.asarray(self._history)
        out: NDArray[np.float64] = np.interp(block.arrival, h[:, 0], h[:, 1])
        return out

    def sent(self) -> list[can.Message]:
        return [] if self.link is None else self.link.sent()

    def health(self) -> dict[str, Any]:
        """The acquisition's link health so far (empty once it is closed)."""
        acq = self.acquisition
        return {} if acq is None else acq.health.snapshot()

    def close(self) -> None:
        """End the link in hold (hold frames at the last value), stop it, close the twin."""
        link, self.link = self.link, None
        try:
            if link is not None:
                link.close()
        finally:
            if self.twin is not None:
                self.twin.close()
