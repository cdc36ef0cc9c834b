"""The rig's devices as rigdaq's production code sees them: small protocols, no implementation.

On a real rig the devices sit at the far end of the bus and rigdaq knows them only by their
frames. Where rigdaq hosts the devices itself (the virtual rig of ``--virtual``, on its own
real-time clock), the driver starts and closes them as a :class:`Twin`, and a live view may ask
the actuator what it did (:class:`Actuator`). The simulator (:mod:`rigdaq.sim`) is one
implementation, chosen at the edge (the command handlers, :mod:`rigdaq.sim.drivers`);
nothing in ``rigdaq.bus``, ``rigdaq.sequence.drivers`` or ``rigdaq.sequence.runner`` imports it.
"""

from __future__ import annotations

from typing import Protocol

__all__ = ["Actuator", "Twin", "Watchdogs"]


class Watchdogs(Protocol):
    """An actuator's watchdog timeouts [s]."""

    @property
    def heartbeat_timeout(self) -> float: ...
    @property
    def counter_timeout(self) -> float: ...


class Actuator(Protocol):
    """What an actuator controller with heartbeat and counter watchdogs says it did (the
    simulated servo; its position is known from its ACTUATOR_FB frames, like hardware's)."""

    @property
    def params(self) -> Watchdogs: ...
    @property
    def tripped(self) -> bool: ...
    @property
    def trips(self) -> int:
        """Trips since the start (a re-arm does not undo one)."""
        ...

    @property
    def last_trip_reason(self) -> str | None:
        """``heartbeat`` or ``counter``: the watchdog of the last trip."""
        ...

    @property
    def released(self) -> bool:
        """Disarmed by silence in hold (no trip)."""
        ...


class Twin(Protocol):
    """The rig's devices hosted by rigdaq: on the bus before the link opens, off after it."""

    @property
    def servo(self) -> Actuator: ...

    def start(self) -> None: ...
    def close(self) -> None: ...
