"""The actuator setpoint stream: fixed-rate SETPOINT frames with counter and heartbeat.

Why not python-can's ``send_periodic``: on SocketCAN it hands the frame to the kernel's
broadcast manager, which keeps repeating the *last* frame if the Python control loop hangs, so
the actuator would hold a stale command with a live-looking bus; elsewhere its thread dies
silently on a send error and catches up on a late schedule with back-to-back bursts. Here one
thread owns the schedule and the frame content:

- ``counter`` (16 bit) advances with every *new* setpoint taken from the producer; when the
  producer is exhausted or stalls, frames keep coming with the last value and the counter
  frozen, which the actuator treats as a lost setpoint source and trips on.
- ``heartbeat`` (8 bit) increments with every frame sent; it stops when the stream stops or
  rigdaq dies, and the actuator trips 50 ms later (docs/bus.md, "Frame layout").
- The schedule is absolute (t_k = t_0 + k T); a period missed entirely is skipped and counted
  (``skipped_periods``), never made up with a burst.
- A send error is counted with its text (``send_errors``, ``last_error``); after
  ``max_consecutive_errors`` in a row the stream stops and :meth:`SetpointStream.check` raises.
- The sender thread asks for real-time scheduling (``SCHED_FIFO``, ``priority``) where the OS
  permits it, so a loaded machine does not hold it off past the heartbeat timeout.
- A bus the stream owns only sends: it is told to receive nothing (SocketCAN) or what it
  receives is discarded each period (``discarded_frames``; python-can's virtual bus queues every
  frame of the channel without bound, and the growing heap's garbage-collection pauses would
  stall this thread past the heartbeat timeout).
"""

from __future__ import annotations

import gc
import math
import os
import queue
import sys
import threading
import time
from collections.abc import Iterable
from enum import IntEnum
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple, cast

import can
import numpy as np

from rigdaq.bus.open import discard_received, open_bus, receive_nothing
from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.can import CanConfig
from rigdaq.errors import BusError, ConfigError, RigdaqError

__all__ = [
    "MODE_HOLD",
    "MODE_RUN",
    "MODE_STOP",
    "REALTIME_PRIORITY",
    "Command",
    "Mode",
    "Setpoint",
    "SetpointCodec",
    "SetpointStream",
    "realtime",
]

SWITCH_INTERVAL = 0.001
"""[s] thread switch interval while a stream runs (see :meth:`SetpointStream.start`)."""
REALTIME_PRIORITY = 20
"""Default ``SCHED_FIFO`` priority of the sender thread (1-99; see :class:`SetpointStream`)."""
MIN_SLEEP = 2e-4
"""[s] the sender sleeps at least this long per frame, even when behind schedule."""


class Mode(IntEnum):
    """The SETPOINT frame's ``mode`` (docs/bus.md): the one set of mode constants."""

    HOLD = 0
    """The actuator keeps its position on its own loop and ignores ``disp_cmd``."""
    RUN = 1
    """Follow ``disp_cmd``; the counter watchdog is armed."""
    STOP = 2
    """Follow the ramp-down rigdaq sends; the counter watchdog is off."""


MODE_HOLD, MODE_RUN, MODE_STOP = Mode.HOLD, Mode.RUN, Mode.STOP
Command = float | tuple[float, int]
"""What a stream's source yields: a displacement [m], or a (displacement, mode) pair."""
_COUNTER_MOD = 1 << 16
_HEARTBEAT_MOD = 1 << 8
_END = object()
_FRAMING = ("counter", "heartbeat", "mode")


class Setpoint(NamedTuple):
    """One decoded SETPOINT frame: command [m], counter, heartbeat, mode (docs/bus.md)."""

    displacement: float
    counter: int
    heartbeat: int
    mode: int


class SetpointCodec:
    """The SETPOINT message of a DBC: id, extended flag, length and layout all from the DBC.

    The one place SETPOINT frames are made and read (the stream, the stepped sender, the
    actuator and the emulator all use it). ``dbc`` is a path, a decoder or an encoder. The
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
                "counter": counter % _COUNTER_MOD,
                "heartbeat": heartbeat % _HEARTBEAT_MOD,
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


class SetpointStream:
    """Stream displacement setpoints [m] from an iterable at a fixed rate.

    Parameters
    ----------
    bus : can.BusABC
        Where SETPOINT frames are sent (the stream does not shut it down unless ``own_bus``).
    encoder : BlockEncoder
        Encoder of the DBC holding ``message``.
    source : iterable of float or of (float, mode) pairs
        Displacement commands [m]; a generator is fine. It is read by a producer thread a few
        values ahead (``lookahead``), so a slow or blocking producer never delays a frame. A
        ``(value, mode)`` pair also sets the mode with the value it travels with.
    rate : float
        Frames per second (default 500 Hz).
    message : str
        DBC message (signals ``disp_cmd``, ``counter``, ``heartbeat``, ``mode``).
    mode : int
        Initial mode: 0 hold, 1 run, 2 stop/ramp-down (settable while running).
    initial : float
        Displacement sent until the producer yields its first value [m].
    priority : int or None
        Real-time (``SCHED_FIFO``) priority for the sender thread where the OS allows it (root,
        ``CAP_SYS_NICE`` or an ``rtprio`` limit); elsewhere, or with None, the thread keeps
        normal scheduling. It sleeps between frames, so it cannot starve the machine.

    Attributes
    ----------
    counter, heartbeat, frames_sent, new_setpoints, stale_frames, skipped_periods : int
        Live counts (``stale_frames``: frames repeating the last value, counter frozen).
    realtime_priority : int or None
        The sender thread's ``SCHED_FIFO`` priority once it runs (None: normal scheduling).
    discarded_frames : int
        Frames received on an owned bus and thrown away (it only sends; none on SocketCAN,
        where the kernel is told to deliver none).
    send_errors, last_error, error : int, str, BusError
        Send failures; ``error`` is set when the stream stopped because of them.
    exhausted : bool
        The source has ended (or failed: ``producer_error`` says how; the counter freezes).
    record_times : bool
        Append each send time (``time.perf_counter``) to ``send_times`` (benchmarks only).
    keep_sent : bool
        Keep every frame sent (stamped with its send time) until :meth:`take_sent` (the
        recorder's ``tx`` channel); off, nothing accumulates (a live view).
    """

    def __init__(
        self,
        bus: can.BusABC,
        encoder: BlockEncoder,
        source: Iterable[Command],
        *,
        rate: float = 500.0,
        message: str = "SETPOINT",
        mode: int = MODE_RUN,
        initial: float = 0.0,
        lookahead: int = 4,
        max_consecutive_errors: int = 50,
        own_bus: bool = False,
        priority: int | None = REALTIME_PRIORITY,
        keep_sent: bool = False,
    ) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"rate must be a positive number of Hz, got {rate}")
        self.bus, self.encoder, self.message = bus, encoder, message
        self.codec = SetpointCodec(encoder, message)
        self.frame_id = self.codec.layout.frame_id
        self.keep_sent = keep_sent
        self._sent: list[can.Message] = []
        self._sent_lock = threading.Lock()
        self.period = 1.0 / rate
        self.mode = mode
        self.value = float(initial)
        self.counter = 0
        self.heartbeat = 0
        self.frames_sent = 0
        self.new_setpoints = 0
        self.stale_frames = 0
        self.skipped_periods = 0
        self.send_errors = 0
        self.last_error: str | None = None
        self.exhausted = False
        self.producer_error: str | None = None
        self.error: BusError | None = None
        self.send_times: list[float] = []
        self.record_times = False
        self.max_consecutive_errors = max_consecutive_errors
        self.priority = priority
        self.realtime_priority: int | None = None
        self._consecutive = 0
        self._own_bus = own_bus
        self.discarded_frames = 0
        self._discard = own_bus and not receive_nothing(bus)
        self._switch_interval: float | None = None
        self._source = iter(source)
        self._queue: queue.Queue[object] = queue.Queue(maxsize=max(1, lookahead))
        self._stop = threading.Event()
        self._sender = threading.Thread(target=self._run, name="rigdaq-setpoint", daemon=True)
        self._producer = threading.Thread(
            target=self._produce, name="rigdaq-setpoint-src", daemon=True
        )

    @classmethod
    def from_config(
        cls, config: CanConfig, source: Iterable[Command], **kwargs: Any
    ) -> SetpointStream:
        """A stream on its own bus, opened from the rig's ``setpoint`` section.

        Keyword arguments override the section (``rate``, ``message``) or go to the constructor.
        """
        sp = config.setpoint
        bus_cfg = config.bus(sp.bus)
        encoder = BlockEncoder(bus_cfg.dbc)
        opts: dict[str, Any] = {"rate": sp.rate, "message": sp.message, **kwargs, "own_bus": True}
        bus = open_bus(bus_cfg)
        try:
            return cls(bus, encoder, source, **opts)
        except (ValueError, KeyError):
            bus.shutdown()
            raise

    def start(self) -> SetpointStream:
        """Start the producer and sender threads.

        Two process-wide settings while the stream runs, so nothing holds the sender off the
        GIL for the actuator's 50 ms heartbeat timeout: the thread switch interval is lowered to
        1 ms (with the default 5 ms a busy process, acquisition, virtual rig and display
        threads, can), and the objects alive at the start are frozen out of the garbage
        collector (``gc.freeze``): a full collection of the ~120,000 objects numpy, scipy,
        cantools and matplotlib leave took 20-50 ms on a 2-core machine, about 1 ms frozen.
        """
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval, SWITCH_INTERVAL))
        gc.freeze()
        self._producer.start()
        self._sender.start()
        return self

    @property
    def running(self) -> bool:
        """True while frames are being sent."""
        return self._sender.is_alive()

    @property
    def pending(self) -> int:
        """Values read ahead from the source and not yet sent."""
        return self._queue.qsize()

    def _produce(self) -> None:
        while not self._stop.is_set():
            item = self._next_item()
            while not self._stop.is_set():
                try:
                    self._queue.put(item, timeout=0.05)
                    break
                except queue.Full:
                    continue
            if item is _END:
                return

    def _next_item(self) -> object:
        """The source's next (value, mode or None), or _END (exhausted, failed, non-finite)."""
        try:
            item = next(self._source, _END)
            if item is _END:
                return _END
            value, mode = item if isinstance(item, tuple) else (item, None)
            value = float(cast(float, value))
            mode = None if mode is None else Mode(mode)
        except (RigdaqError, ValueError, TypeError, ArithmeticError, LookupError) as exc:
            self.producer_error = f"{type(exc).__name__}: {exc}"
            return _END
        if not math.isfinite(value):
            self.producer_error = f"non-finite setpoint {value!r}"
            return _END
        return value, mode

    def _next_value(self) -> bool:
        try:
            item = self._queue.get_nowait()
        except queue.Empty:
            return False
        if item is _END:
            self.exhausted = True
            return False
        value, mode = cast(tuple[float, Mode | None], item)
        self.value = value
        if mode is not None:
            self.mode = mode
        self.counter = (self.counter + 1) % _COUNTER_MOD
        self.new_setpoints += 1
        return True

    def _send_one(self) -> None:
        if self.exhausted or not self._next_value():
            self.stale_frames += 1
        self.heartbeat = (self.heartbeat + 1) % _HEARTBEAT_MOD
        msg = self.codec.frame(self.value, self.counter, self.heartbeat, self.mode, time.time())
        try:
            self.bus.send(msg)
        except (can.CanError, OSError) as exc:
            self.send_errors += 1
            self._consecutive += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            return
        self._consecutive = 0
        self.frames_sent += 1
        if self.keep_sent:
            with self._sent_lock:
                self._sent.append(msg)
        if self.record_times:
            self.send_times.append(time.perf_counter())

    def take_sent(self) -> list[can.Message]:
        """The frames sent since the last call (``keep_sent``), oldest first."""
        with self._sent_lock:
            out, self._sent = self._sent, []
        return out

    def _run(self) -> None:
        if self.priority is not None:
            self.realtime_priority = realtime(self.priority)
        t0 = time.perf_counter()
        k = 0
        while not self._stop.is_set():
            self._send_one()
            if self._discard:
                self.discarded_frames += discard_received(self.bus)
            if self._consecutive >= self.max_consecutive_errors:
                self.error = BusError(
                    f"setpoint stream stopped after {self._consecutive} send errors: "
                    f"{self.last_error}"
                )
                return
            k += 1
            late = time.perf_counter() - (t0 + k * self.period)
            if late > self.period:
                skip = int(late // self.period)
                self.skipped_periods += skip
                k += skip
            # never a busy loop: behind schedule, a real-time thread would keep the CPU from
            # every normal one (a slow or single-CPU machine), so it always sleeps a little
            delay = max(t0 + k * self.period - time.perf_counter(), MIN_SLEEP)
            if self._stop.wait(delay):
                return

    def check(self) -> None:
        """Raise the BusError that stopped the stream, if any."""
        if self.error is not None:
            raise self.error

    def stop(self) -> None:
        """Stop sending (the heartbeat stops with it); idempotent. Shuts an owned bus down."""
        self._stop.set()
        if self._sender.is_alive():
            self._sender.join()
        if self._producer.is_alive():
            # A producer blocked inside its generator cannot be interrupted; it is a daemon
            # thread and exits on its next value.
            self._producer.join(timeout=0.2)
        if self._own_bus:
            self.bus.shutdown()
        if self._switch_interval is not None:
            sys.setswitchinterval(self._switch_interval)
            self._switch_interval = None
            gc.unfreeze()

    def __enter__(self) -> SetpointStream:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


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
