"""The actuator setpoint link's rules: SETPOINT frames, their modes, counter, heartbeat, schedule.

One set of rules for every sender (the sender process of the real-time links,
:mod:`rigdaq.bus.sender`, and the stepped sender of the simulator), as pure steps with no I/O
and no thread:

- :func:`next_setpoint`: the ``counter`` (16 bit) advances with every *new* setpoint; with none
  ready the frame repeats the last value with the counter frozen (stale), which the actuator
  treats as a lost setpoint source and trips on in run mode. The ``heartbeat`` (8 bit)
  advances with every frame sent; it stops when the sender stops or rigdaq dies, and the
  actuator trips 50 ms later (docs/bus.md).
- :func:`next_slot`: the schedule is absolute (t_k = t_0 + k T); a period missed entirely is
  skipped and counted, never made up with a burst.
- :func:`closing`: a link ends in hold (``HOLD_FRAMES`` hold frames, after a ramp to zero in
  stop mode where asked), so the actuator is released, not tripped, when the frames stop.

Why no python-can ``send_periodic``: on SocketCAN it hands the frame to the kernel's broadcast
manager, which keeps repeating the *last* frame if the Python control loop hangs, so the
actuator would hold a stale command with a live-looking bus; elsewhere its thread dies silently
on a send error and catches up on a late schedule with back-to-back bursts.
:class:`SetpointCodec` makes and reads the frames; :func:`realtime` asks for ``SCHED_FIFO``.
"""

from __future__ import annotations

import os
from enum import IntEnum
from pathlib import Path
from typing import NamedTuple

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.errors import ConfigError

__all__ = [
    "HOLD_FRAMES",
    "MIN_SLEEP",
    "MODE_HOLD",
    "MODE_RUN",
    "MODE_STOP",
    "REALTIME_PRIORITY",
    "Mode",
    "Setpoint",
    "SetpointCodec",
    "closing",
    "next_setpoint",
    "next_setpoints",
    "next_slot",
    "realtime",
]

REALTIME_PRIORITY = 20
"""Default ``SCHED_FIFO`` priority of a setpoint sender (1-99; see :func:`realtime`)."""
MIN_SLEEP = 2e-4
"""[s] a sender sleeps at least this long per frame, even when behind schedule: a real-time
sender in a busy loop would keep the CPU from every normal thread (a slow or 1-CPU machine)."""
HOLD_FRAMES = 5
"""Hold frames a link sends before it stops (:func:`closing`)."""
COUNTER_MOD = 1 << 16
HEARTBEAT_MOD = 1 << 8


class Mode(IntEnum):
    """The SETPOINT frame's ``mode`` (docs/bus.md): the one set of mode constants."""

    HOLD = 0
    """The actuator keeps its position on its own loop and ignores ``disp_cmd``."""
    RUN = 1
    """Follow ``disp_cmd``; the counter watchdog is armed."""
    STOP = 2
    """Follow the ramp-down rigdaq sends; the counter watchdog is off."""


MODE_HOLD, MODE_RUN, MODE_STOP = Mode.HOLD, Mode.RUN, Mode.STOP
_FRAMING = ("counter", "heartbeat", "mode")


class Setpoint(NamedTuple):
    """One decoded SETPOINT frame: command [m], counter, heartbeat, mode (docs/bus.md)."""

    displacement: float
    counter: int
    heartbeat: int
    mode: int


class SetpointCodec:
    """The SETPOINT message of a DBC: id, extended flag, length and layout all from the DBC.

    The one place SETPOINT frames are made and read (the sender process, the stepped sender,
    the actuator and the emulator all use it). ``dbc`` is a path, a decoder or an encoder. The
    command is the message's one signal besides ``counter``, ``heartbeat`` and ``mode``
    (``command``): ``disp_cmd`` [m] of the leg rig, ``force_cmd`` [N] of the calibration rig.
    """

    def __init__(
        self, dbc: str | Path | BlockDecoder | BlockEncoder, message: str = "SETPOINT"
    ) -> None:
        if isinstance(dbc, BlockEncoder):
            self.encoder = dbc
        else:
            self.encoder = BlockEncoder(dbc.db if isinstance(dbc, BlockDecoder) else dbc)
        self.layout = self.encoder.decoder.message(message)
        commands = [s.name for s in self.layout.signals if s.name not in _FRAMING]
        if len(commands) != 1:
            raise ConfigError(
                "DBC", message, commands, "one command signal besides counter, heartbeat, mode"
            )
        self.command = commands[0]

    def frame(
        self, value: float, counter: int, heartbeat: int, mode: int, timestamp: float = 0.0
    ) -> can.Message:
        """One SETPOINT frame (the command saturates at the layout's range)."""
        data = self.encoder.encode(
            self.layout.name,
            {
                self.command: np.array([value]),
                "counter": counter % COUNTER_MOD,
                "heartbeat": heartbeat % HEARTBEAT_MOD,
                "mode": int(mode),
            },
            saturate=True,
        )
        return can.Message(
            timestamp=timestamp,
            arbitration_id=self.layout.frame_id,
            is_extended_id=self.layout.is_extended,
            is_fd=self.layout.is_fd,
            data=data[0].tobytes(),
        )

    def matches(self, msg: can.Message) -> bool:
        """A well-formed SETPOINT data frame (id, id kind and length as in the DBC)."""
        return (
            not msg.is_error_frame
            and not msg.is_remote_frame
            and msg.arbitration_id == self.layout.frame_id
            and msg.is_extended_id == self.layout.is_extended
            and len(msg.data) == self.layout.length
        )

    def decode(self, msg: can.Message) -> Setpoint:
        """Decode one SETPOINT frame."""
        data = np.frombuffer(bytes(msg.data), dtype=np.uint8)[None, :]
        v = self.encoder.decoder.decode_message(self.layout.name, data)
        return Setpoint(
            displacement=float(v[self.command][0]),
            counter=int(v["counter"][0]),
            heartbeat=int(v["heartbeat"][0]),
            mode=int(v["mode"][0]),
        )


def next_setpoint(last: Setpoint, value: float | None = None, mode: int | None = None) -> Setpoint:
    """The frame after ``last``: the setpoint rules in one pure step (no I/O, no clock).

    A new ``value`` advances the counter (16 bit); without one (None: no new setpoint ready)
    the frame repeats the last value with the counter frozen, a stale frame, which an actuator
    in run mode trips on once its counter timeout passes. The heartbeat (8 bit) advances with
    every frame, so it stops only when the frames stop. ``mode`` is the frame's mode (default:
    the last one). ``last`` is the state: start from ``Setpoint(initial, 0, 0, mode)``.
    """
    counter = last.counter if value is None else (last.counter + 1) % COUNTER_MOD
    return Setpoint(
        displacement=last.displacement if value is None else float(value),
        counter=counter,
        heartbeat=(last.heartbeat + 1) % HEARTBEAT_MOD,
        mode=last.mode if mode is None else int(mode),
    )


def next_setpoints(last: Setpoint, n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The counters and heartbeats of ``n`` frames after ``last``, each with a new value:
    :func:`next_setpoint` applied ``n`` times, as arrays (for a stepped sender's block)."""
    step = 1 + np.arange(n, dtype=np.int64)
    return (last.counter + step) % COUNTER_MOD, (last.heartbeat + step) % HEARTBEAT_MOD


def next_slot(k: int, elapsed: float, period: float) -> tuple[int, int]:
    """The schedule rule after frame ``k`` went out, ``elapsed`` [s] after the first: the next
    frame's slot (due at slot * ``period`` after the first) and the periods skipped.

    The schedule is absolute (t_k = t_0 + k T): a period missed entirely is skipped and counted,
    never made up with a burst of back-to-back frames.
    """
    k += 1
    late = elapsed - k * period
    skip = int(late // period) if late > period else 0
    return k + skip, skip


def closing(last: float, rate: float, ramp_rate: float | None = None) -> list[tuple[float, Mode]]:
    """The (value, mode) pairs a link sends before it stops, so it ends in hold.

    ``HOLD_FRAMES`` hold frames at the ``last`` value; with ``ramp_rate`` [unit/s] a ramp to
    zero in stop mode at that rate comes first (``rate``: setpoints per second), and the hold
    is at zero. When the frames stop after a hold the actuator is released, not tripped.
    """
    n = int(abs(last) / ramp_rate * rate) if ramp_rate else 0
    ramp = [(float(v), Mode.STOP) for v in np.linspace(last, 0.0, n + 1)[1:]] if n else []
    hold = 0.0 if ramp_rate else float(last)
    return [*ramp, *[(hold, Mode.HOLD)] * HOLD_FRAMES]


def realtime(priority: int) -> int | None:
    """Give the calling thread ``SCHED_FIFO`` at ``priority``; None where not permitted.

    Under load the OS, not the GIL, is what holds a normal thread off its period: with the full
    test suite running beside the demo's live view the sender's largest gap was 11-39 ms with
    normal scheduling and 7-16 ms with this (3 runs each).
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):  # no permission, or not Linux
        return None
    return priority
