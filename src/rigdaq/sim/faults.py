"""Fault injection for the virtual rig: the link faults a real CAN network shows, on schedule.

Faults are small immutable records naming the sample (tick of the shared clock) at which they act;
:class:`FaultInjector` applies them to the frames of each sample as the rig sends them, and keeps
a :class:`FaultLog` of exactly what it did, so a test can compare the acquisition's link-health
record with what was injected:

- :class:`DropFrames`: frames of one message vanish (counter gaps).
- :class:`RandomDrops`: each device frame vanishes with a probability (seeded).
- :class:`CorruptDlc`: a frame arrives with fewer data bytes than the DBC says.
- :class:`UnknownIds`: extra data frames with an id the DBC does not know.
- :class:`ErrorBurst`: a burst of error frames (SocketCAN error class bits in the id).
- :class:`BusOff`: the error frame a controller reports on bus-off,
  ``can.Message(is_error_frame=True, arbitration_id=0x40)``; frames of the following
  ``silent`` samples are lost while the controller recovers.
- :class:`Stall`: the device network falls silent for some samples (no frame at all); the sample
  clock runs on, so the counters resume with a gap.
- :class:`DuplicateFrames`: a message's frame is sent twice in its sample.
- :class:`DelayFrames`: a message's frame is held back and sent with a later sample's frames
  (late: with a counter, once its sample was emitted, it is counted ``late_frames``; without
  one it lands in the later sample, a duplicate there and a gap in its own).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

CAN_ERR_PROT = 0x008
CAN_ERR_BUSOFF = 0x040
CAN_ERR_DLC = 8


@dataclass(frozen=True)
class DropFrames:
    """Drop the frames of ``message`` in samples ``start`` .. ``start + count - 1``."""

    message: str
    start: int
    count: int = 1


@dataclass(frozen=True)
class RandomDrops:
    """From sample ``start`` on, drop each device frame with ``probability`` (of ``messages``,
    or of every message when empty), for ``samples`` samples (0: for ever)."""

    probability: float
    start: int = 0
    samples: int = 0
    messages: tuple[str, ...] = ()


@dataclass(frozen=True)
class CorruptDlc:
    """Send the frame of ``message`` in ``sample`` with only ``length`` data bytes."""

    message: str
    sample: int
    length: int = 6


@dataclass(frozen=True)
class UnknownIds:
    """Send ``count`` data frames with the unknown ``arbitration_id`` in ``sample``."""

    sample: int
    arbitration_id: int = 0x7E0
    count: int = 1


@dataclass(frozen=True)
class ErrorBurst:
    """Send ``count`` error frames of class ``error_class`` (default: protocol) in ``sample``."""

    sample: int
    count: int = 5
    error_class: int = CAN_ERR_PROT


@dataclass(frozen=True)
class BusOff:
    """Report bus-off in ``sample``; the device frames of the next ``silent`` samples are lost."""

    sample: int
    silent: int = 0


@dataclass(frozen=True)
class Stall:
    """No frame at all in samples ``start`` .. ``start + samples - 1``."""

    start: int
    samples: int


@dataclass(frozen=True)
class DuplicateFrames:
    """Send the frame of ``message`` twice in samples ``start`` .. ``start + count - 1``."""

    message: str
    start: int
    count: int = 1


@dataclass(frozen=True)
class DelayFrames:
    """Hold the frame of ``message`` of samples ``start`` .. ``start + count - 1`` back: each
    is sent after the frames of the sample ``by`` samples later."""

    message: str
    start: int
    count: int = 1
    by: int = 1


Fault = (
    DropFrames
    | RandomDrops
    | CorruptDlc
    | UnknownIds
    | ErrorBurst
    | BusOff
    | Stall
    | DuplicateFrames
    | DelayFrames
)


@dataclass
class FaultLog:
    """What the injector did, in the terms of the link-health record.

    ``dropped`` frames removed per message (drops, stalls and bus-off silence together);
    ``wrong_dlc`` frames sent short per message; ``unknown_ids`` frames per unknown id;
    ``error_frames`` error frames sent (bus-off included), ``bus_off`` bus-off frames;
    ``silent_samples`` samples in which no device frame at all was sent; ``duplicated`` and
    ``delayed`` frames sent twice and sent late, per message.
    """

    dropped: dict[str, int] = field(default_factory=dict)
    wrong_dlc: dict[str, int] = field(default_factory=dict)
    unknown_ids: dict[int, int] = field(default_factory=dict)
    error_frames: int = 0
    bus_off: int = 0
    silent_samples: int = 0
    duplicated: dict[str, int] = field(default_factory=dict)
    delayed: dict[str, int] = field(default_factory=dict)

    @property
    def frames_dropped(self) -> int:
        """All device frames removed."""
        return sum(self.dropped.values())


def _bump(d: dict[Any, int], key: Any, n: int = 1) -> None:
    d[key] = d.get(key, 0) + n


class FaultInjector:
    """Applies a schedule of faults to the frames of each sample.

    Parameters
    ----------
    faults : iterable of Fault
        The schedule (more can be added with :meth:`add`).
    names : mapping of int to str
        Frame id -> DBC message name of the device frames (for per-message logging).
    seed : int
        Seed of :class:`RandomDrops`.
    """

    def __init__(
        self, faults: Iterable[Fault] = (), names: Mapping[int, str] | None = None, seed: int = 0
    ) -> None:
        self.faults: list[Fault] = []
        self.names = dict(names or {})
        self.log = FaultLog()
        self._rng = np.random.default_rng(seed)
        self._held: dict[int, list[can.Message]] = {}  # sample -> delayed frames sent after it
        for f in faults:
            self.add(f)

    def add(self, fault: Fault) -> None:
        """Schedule one more fault (validated)."""
        _check(fault)
        if isinstance(fault, UnknownIds) and fault.arbitration_id in self.names:
            raise ValueError(
                f"0x{fault.arbitration_id:X} is a known id ({self.names[fault.arbitration_id]})"
            )
        self.faults.append(fault)

    def apply(self, sample: int, frames: list[can.Message], timestamp: float) -> list[can.Message]:
        """The frames actually sent in ``sample`` (device frames in, faults applied)."""
        if not self.faults:
            return frames
        held = self._held.pop(sample, [])
        if self._silent(sample):
            for m in frames:
                _bump(self.log.dropped, self._name(m))
            self.log.silent_samples += 1 if frames else 0
            return held + self._extra(sample, timestamp)
        out: list[can.Message] = []
        for m in frames:
            one = self._one(sample, m)
            if one is not None:
                out += [one, *self._twice(sample, one)]
        return out + held + self._extra(sample, timestamp)

    def _twice(self, sample: int, msg: can.Message) -> list[can.Message]:
        name = self._name(msg)
        for f in self.faults:
            if isinstance(f, DuplicateFrames) and f.message == name and _during(f, sample):
                _bump(self.log.duplicated, name)
                return [_with_data(msg, bytes(msg.data))]
        return []

    def _name(self, msg: can.Message) -> str:
        return self.names.get(msg.arbitration_id, f"0x{msg.arbitration_id:X}")

    def _silent(self, sample: int) -> bool:
        for f in self.faults:
            if isinstance(f, Stall) and f.start <= sample < f.start + f.samples:
                return True
            if isinstance(f, BusOff) and f.sample < sample <= f.sample + f.silent:
                return True
        return False

    def _one(self, sample: int, msg: can.Message) -> can.Message | None:
        name = self._name(msg)
        for f in self.faults:
            if isinstance(f, DropFrames) and f.message == name:
                if f.start <= sample < f.start + f.count:
                    _bump(self.log.dropped, name)
                    return None
            elif isinstance(f, RandomDrops) and self._random_hit(f, sample, name):
                _bump(self.log.dropped, name)
                return None
            elif isinstance(f, DelayFrames) and f.message == name and _during(f, sample):
                _bump(self.log.delayed, name)
                self._held.setdefault(sample + f.by, []).append(msg)
                return None
        for f in self.faults:
            if isinstance(f, CorruptDlc) and f.message == name and f.sample == sample:
                _bump(self.log.wrong_dlc, name)
                return _with_data(msg, bytes(msg.data)[: f.length])
        return msg

    def _random_hit(self, f: RandomDrops, sample: int, name: str) -> bool:
        active = sample >= f.start and (f.samples == 0 or sample < f.start + f.samples)
        chosen = not f.messages or name in f.messages
        return active and chosen and bool(self._rng.random() < f.probability)

    def _extra(self, sample: int, t: float) -> list[can.Message]:
        out: list[can.Message] = []
        for f in self.faults:
            if isinstance(f, UnknownIds) and f.sample == sample:
                _bump(self.log.unknown_ids, f.arbitration_id, f.count)
                out += [_data_frame(f.arbitration_id, t) for _ in range(f.count)]
            elif isinstance(f, ErrorBurst) and f.sample == sample:
                self.log.error_frames += f.count
                out += [_error_frame(f.error_class, t) for _ in range(f.count)]
            elif isinstance(f, BusOff) and f.sample == sample:
                self.log.error_frames += 1
                self.log.bus_off += 1
                out.append(_error_frame(CAN_ERR_BUSOFF, t))
        return out


def _during(f: DuplicateFrames | DelayFrames, sample: int) -> bool:
    return f.start <= sample < f.start + f.count


def _check(f: Fault) -> None:
    counts = {
        DropFrames: ("count",),
        DuplicateFrames: ("count",),
        DelayFrames: ("count", "by"),
        Stall: ("samples",),
        ErrorBurst: ("count",),
        UnknownIds: ("count",),
    }
    for name in counts.get(type(f), ()):
        if getattr(f, name) < 1:
            raise ValueError(f"{type(f).__name__}.{name} must be >= 1, got {getattr(f, name)}")
    if isinstance(f, RandomDrops) and not 0.0 <= f.probability <= 1.0:
        raise ValueError(f"RandomDrops.probability must be in [0, 1], got {f.probability}")
    if isinstance(f, CorruptDlc) and not 0 <= f.length < 8:
        raise ValueError(f"CorruptDlc.length must be 0..7 bytes, got {f.length}")
    if isinstance(f, UnknownIds) and not 0 <= f.arbitration_id <= 0x7FF:
        raise ValueError(f"UnknownIds.arbitration_id must be an 11-bit id, got {f.arbitration_id}")


def _with_data(msg: can.Message, data: bytes) -> can.Message:
    return can.Message(
        timestamp=msg.timestamp,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        data=data,
    )


def _data_frame(arbitration_id: int, t: float) -> can.Message:
    return can.Message(
        timestamp=t, arbitration_id=arbitration_id, is_extended_id=False, data=bytes(8)
    )


def _error_frame(error_class: int, t: float) -> can.Message:
    return can.Message(
        timestamp=t,
        arbitration_id=error_class,
        is_error_frame=True,
        is_extended_id=False,
        data=bytes(CAN_ERR_DLC),
    )
