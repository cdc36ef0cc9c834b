"""The rig's devices as rigdaq's production code sees them: small protocols, no implementation.

On a real rig the devices sit at the far end of the bus and rigdaq knows them only by their
frames. Where rigdaq hosts the devices itself (the virtual rig of ``--virtual``, on its own
real-time clock), the driver starts and closes them as a :class:`Twin`, and a live view may ask
the actuator what it did (:class:`Actuator`). The runner moves a leg rig through a
:class:`Driver`, the calibration procedure a calibration rig through a :class:`Bench`; each has
a real-time implementation on the rig's bus (:class:`rigdaq.sequence.drivers.RealtimeDriver`,
:class:`rigdaq.calibrate.busbench.BusBench`, both on :class:`rigdaq.bus.link.RealtimeLink`) and
a simulated one, and one contract suite runs them all through the same assertions
(tests/contract.py and tests/sequence/test_contract.py for drivers, tests/bench_contract.py and
tests/calibrate/test_bench_contract.py for benches). The simulator (:mod:`rigdaq.sim`) is
chosen at the edge (the command handlers); nothing in ``rigdaq.bus``,
``rigdaq.sequence.drivers`` or ``rigdaq.sequence.runner`` imports it.
"""

from __future__ import annotations

from typing import Any, Protocol, TypeVar, runtime_checkable

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.acquire import AcquiredBlock
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.setpoint import MODE_RUN
from rigdaq.config.can import CanConfig

__all__ = ["Actuator", "Bench", "Driver", "Twin", "Watchdogs"]

PhaseT = TypeVar("PhaseT", contravariant=True)
DataT = TypeVar("DataT", covariant=True)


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


class Driver(Protocol):
    """What the runner needs from a leg rig: the only way the actuator is moved.

    ``advance(setpoints, mode)`` commands one value per sample period; ``poll()`` returns what
    the acquisition has received since (raw frames per bus and aligned samples);
    ``commanded(samples)`` gives the setpoint in force at each sample (for the tracking-error
    limit); ``sent()`` the frames sent since the last call (recorded as ``tx``); ``health()``
    the link health so far (a ``LinkHealth.snapshot()``: lost and incomplete samples, bus-offs,
    CANopen node faults), so the runner never reaches past its driver; ``close()`` ends the
    link in hold.
    """

    config: CanConfig
    columns: tuple[str, ...]

    def advance(self, setpoints: NDArray[np.float64], mode: int = MODE_RUN) -> None: ...
    def poll(self) -> AcquiredBlock: ...
    def commanded(self, block: SampleBlock) -> NDArray[np.float64]: ...
    def sent(self) -> list[can.Message]: ...
    def health(self) -> dict[str, Any]: ...
    def close(self) -> None: ...


@runtime_checkable
class Bench(Protocol[PhaseT, DataT]):
    """A calibration rig as the calibration session drives it: ``drive(phase)`` runs one phase
    (its commanded force per sample [N] at ``rate`` [Hz]) and returns what it produced, the
    cell's bridge ratio and the reference force per sample (``Bench[Phase, PhaseData]`` of
    :mod:`rigdaq.calibrate.phases`); every frame sent and received goes to the bench's sink
    (the run's recorder); ``close()`` ends the session in hold and is safe twice; a bench is a
    context manager. A lost link, a tripped actuator or lost frames raise (``BusError``,
    ``CalibrationError``): nothing is fitted on them. (The procedure itself needs only ``rate``
    and ``drive``, so a recorded session replays through it too.)
    """

    config: CanConfig
    rate: float

    def drive(self, phase: PhaseT) -> DataT: ...
    def close(self) -> None: ...
    def __enter__(self) -> Bench[PhaseT, DataT]: ...
    def __exit__(self, *exc: object) -> None: ...
