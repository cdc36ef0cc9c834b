"""The virtual rig as a driver: stepped (as fast as possible) or on its own real-time clock.

Simulator code, so it lives in sim/: the command handlers (the edge where the simulator is
chosen) take their virtual drivers from here, and :mod:`rigdaq.sequence` imports no simulator
code.

:func:`realtime_driver` runs the virtual rig exactly on the hardware path: the rig's devices in
a process of their own (``rigdaq emulate``, :class:`rigdaq.sim.hosted.EmulatorProcess`), the
setpoint sender in another (:class:`rigdaq.bus.sender.SetpointProcess`), and the acquisition
in rigdaq's, on a bus all of them reach. python-can's ``virtual`` bus exists only inside one
process, so a rig file on ``virtual`` is moved to ``udp_multicast`` on a multicast group
private to this process and link.
"""

from __future__ import annotations

import itertools
import os
import zlib
from collections.abc import Iterable
from typing import Any

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.acquire import AcquiredBlock
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.setpoint import MODE_RUN as RUN
from rigdaq.config.rig import Rig
from rigdaq.config.truth import SimTruth, load_truth
from rigdaq.errors import ConfigError
from rigdaq.sequence.drivers import RealtimeDriver
from rigdaq.sim.faults import Fault
from rigdaq.sim.hosted import EmulatorProcess
from rigdaq.sim.loopback import SimLoop, wait_received

__all__ = ["SteppedDriver", "private_group", "realtime_driver"]

_links = itertools.count()


def private_group(name: str) -> str:
    """A ``udp_multicast`` group of this process's own for the link ``name`` (239.74.0.0/16,
    organisation-local scope)."""
    h = zlib.crc32(f"{os.getpid()}:{name}".encode())
    return f"239.74.{(h >> 8) & 0xFF}.{h & 0xFF}"


def realtime_driver(
    rig: Rig,
    *,
    faults: Iterable[str] = (),
    interface: str | None = None,
    channel: str | None = None,
    **options: float,
) -> RealtimeDriver:
    """The real-time driver on the rig's virtual twin (``--virtual --realtime``, the live
    view): ``rigdaq emulate`` in a process of its own (:class:`EmulatorProcess`, ``faults``
    are its ``--fault`` specs) on the rig file's bus, or the one given; python-can's
    in-process ``virtual`` becomes a ``udp_multicast`` group private to this link. ``options``
    go to :class:`RealtimeDriver` (``buffer``, ``link_timeout``)."""
    if rig.simulation is None:
        raise ConfigError(rig.path, "simulation", None, "a simulation file for --virtual")
    first = rig.can.bus(rig.can.setpoint.bus)
    iface, chan = interface or first.interface, channel or first.channel
    if iface == "virtual":
        iface, chan = "udp_multicast", private_group(f"{chan}-{next(_links)}")
    twin = EmulatorProcess(
        rig.path,
        interface=iface,
        channel=chan,
        actuator=load_truth(rig.simulation).actuator,
        faults=faults,
    )
    return RealtimeDriver(rig, twin=twin, interface=iface, channel=chan, **options)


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

    def health(self) -> dict[str, Any]:
        """The acquisition's link health so far."""
        return self.acquisition.health.snapshot()

    def close(self) -> None:
        self.loop.close()
