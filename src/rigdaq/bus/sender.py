"""The setpoint sender in its own process, fed through shared memory (no GIL holder delays it).

Under load a sender thread shares the GIL with everything else rigdaq runs (acquisition,
recorder, virtual rig, display), and any of them that the OS preempts while holding it holds
the sender off past the actuator's 50 ms heartbeat timeout. :class:`SetpointProcess` sends the
SETPOINT frames from a child process with its own interpreter (``spawn``), real-time priority
where permitted, and its own bus; the parent writes values into a shared ring and reads back
every frame sent. The frame rules are the pure steps of :mod:`rigdaq.bus.setpoint`
(``next_setpoint``, ``next_slot``):

- the counter advances only with a new value from the ring; with none waiting the frame repeats
  the last value with the counter frozen (stale);
- the heartbeat changes with every frame; it stops when the child stops, and the child stops
  when its parent dies (checked every period), so a killed rigdaq trips the actuator;
- the schedule is absolute; a period missed entirely is skipped and counted.

Layout of the shared block (int64 words, then the rings): see ``_Shared``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from multiprocessing.shared_memory import SharedMemory
from pathlib import Path
from typing import Any

import can
import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.setpoint import (
    MIN_SLEEP,
    REALTIME_PRIORITY,
    Mode,
    Setpoint,
    SetpointCodec,
    next_setpoint,
    next_slot,
    realtime,
)
from rigdaq.config.can import BusConfig, CanConfig
from rigdaq.errors import BusError, ConfigError

__all__ = ["SetpointProcess", "open_sender"]

# control words
_WRITE, _READ, _STOP, _MODE, _SENT, _STALE, _SKIPPED, _ERRORS, _ALIVE, _PRIO, _FAILED = range(11)
_WORDS = 16
_SENT_FIELDS = 4  # send time [s], value [m], counter, heartbeat * 256 + mode
_MAX_ERRORS = 50


def open_sender(config: CanConfig, buffer: float, source: object = "rig file") -> SetpointProcess:
    """A sender process for the setpoint section of ``config`` holding at most ``buffer``
    seconds of values (not started).

    Raises
    ------
    ConfigError
        The setpoint bus is python-can's ``virtual``: that bus exists only inside one process,
        so no other process can send on it (run the virtual rig over ``udp_multicast``).
    """
    sp = config.setpoint
    bus = config.bus(sp.bus)
    if bus.interface == "virtual":
        raise ConfigError(
            source, f"can.buses.{bus.name}.interface", bus.interface,
            "a bus other processes can reach (udp_multicast, socketcan, ...): the setpoint "
            "sender is a process of its own",
        )  # fmt: skip
    n = max(2, round(buffer * sp.rate))
    return SetpointProcess(bus, rate=sp.rate, message=sp.message, capacity=n)


class _Shared:
    """Views of the shared block: control words, the value ring and the sent ring."""

    def __init__(self, shm: SharedMemory, size: int, sent_size: int) -> None:
        buf = shm.buf
        self.ctl: NDArray[np.int64] = np.ndarray((_WORDS,), np.int64, buf, 0)
        off = _WORDS * 8
        self.values: NDArray[np.float64] = np.ndarray((size,), np.float64, buf, off)
        off += size * 8
        self.modes: NDArray[np.int64] = np.ndarray((size,), np.int64, buf, off)
        off += size * 8
        self.sent: NDArray[np.float64] = np.ndarray((sent_size, _SENT_FIELDS), np.float64, buf, off)

    @staticmethod
    def nbytes(size: int, sent_size: int) -> int:
        return _WORDS * 8 + size * 16 + sent_size * _SENT_FIELDS * 8


#: The sender child's command line (then its shared-memory name and its spec as JSON).
CHILD = (sys.executable, "-m", "rigdaq._startup", "rigdaq.bus.sender")


class SetpointProcess:
    """Stream setpoints [m] from a child process at a fixed rate (see the module docstring).

    Parameters
    ----------
    bus : BusConfig
        The bus to send on; the child opens its own instance (told to receive nothing).
    rate : float
        Frames per second.
    message : str
        The DBC's setpoint message.
    capacity : int
        Values the ring holds (the producer is refused more; the driver bounds what it queues).
    mode : int
        Mode until the first value (and of stale frames before it).
    priority : int or None
        ``SCHED_FIFO`` priority for the child where permitted.
    sent_size : int
        Frames the sent ring holds; :meth:`take_sent` must be called within that many periods
        (``sent_lost`` counts what was overwritten unread).
    """

    def __init__(
        self,
        bus: BusConfig,
        *,
        rate: float = 500.0,
        message: str = "SETPOINT",
        capacity: int = 1024,
        mode: int = Mode.HOLD,
        priority: int | None = REALTIME_PRIORITY,
        sent_size: int = 1 << 15,
    ) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"rate must be a positive number of Hz, got {rate}")
        self.bus_config, self.rate, self.message = bus, float(rate), message
        self.period = 1.0 / self.rate
        self.codec = SetpointCodec(bus.dbc, message)
        self.capacity, self.sent_size = capacity, sent_size
        self._shm = SharedMemory(create=True, size=_Shared.nbytes(capacity, sent_size))
        self._sh = _Shared(self._shm, capacity, sent_size)
        self._ctl = self._sh.ctl  # a copy once stopped, so the counts stay readable
        self._ctl[:] = 0
        self._ctl[_MODE] = int(mode)
        self._ctl[_PRIO] = -1
        self._taken = 0
        self.sent_lost = 0
        self._priority = priority
        self._proc: Any = None
        self.error: BusError | None = None

    # --- lifecycle
    def start(self, timeout: float = 300.0) -> SetpointProcess:
        """Start the child and wait until its first frame went out (``timeout`` only bounds a
        hang: a child that dies is seen at once; under CPU emulation its imports take a minute).

        The child is a fresh interpreter (``python -m rigdaq._startup rigdaq.bus.sender``:
        without python-can's MF4 logger, see :mod:`rigdaq._startup`), not a fork of this
        threaded process and not multiprocessing's spawn, which would import the caller's main
        script again.
        """
        b = self.bus_config
        spec = {
            "name": b.name, "interface": b.interface, "channel": b.channel,
            "bitrate": b.bitrate, "fd": b.fd, "dbc": str(b.dbc),
            "message": self.message, "rate": self.rate, "capacity": self.capacity,
            "sent_size": self.sent_size, "priority": self._priority, "parent": os.getpid(),
        }  # fmt: skip
        self._proc = subprocess.Popen(
            [*CHILD, self._shm.name, json.dumps(spec)],
            stdin=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + timeout
        while self._ctl[_SENT] == 0:
            if self._proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise BusError(f"setpoint sender did not start on {b.name!r}")
            time.sleep(0.005)
        return self

    @property
    def running(self) -> bool:
        """True while the child sends."""
        alive = self._proc is not None and self._proc.poll() is None
        if alive and self._ctl[_FAILED]:
            self.error = BusError(f"setpoint sender stopped after {_MAX_ERRORS} send errors")
        return alive and not self._ctl[_FAILED]

    def stop(self) -> None:
        """Stop sending (the heartbeat stops with it) and free the shared block; idempotent."""
        if self._proc is not None:
            self._ctl[_STOP] = 1
            try:
                self._proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            self._proc = None
        if self._shm is not None:
            self._ctl = self._ctl.copy()
            self._sh = None  # type: ignore[assignment]
            self._shm.close()
            self._shm.unlink()
            self._shm = None  # type: ignore[assignment]

    # --- producer side
    @property
    def pending(self) -> int:
        """Values written and not yet sent."""
        return int(self._ctl[_WRITE] - self._ctl[_READ])

    def put(self, value: float, mode: int) -> bool:
        """Queue one value with its mode; False (nothing queued) when the ring is full."""
        ctl = self._ctl
        w = int(ctl[_WRITE])
        if w - int(ctl[_READ]) >= self.capacity:
            return False
        self._sh.values[w % self.capacity] = value
        self._sh.modes[w % self.capacity] = int(mode)
        ctl[_WRITE] = w + 1  # published after the value: the child reads up to here
        return True

    def set_mode(self, mode: int) -> None:
        """The mode of the frames from now on (stale frames included)."""
        self._ctl[_MODE] = int(mode)

    @property
    def mode(self) -> int:
        return int(self._ctl[_MODE])

    @property
    def frames_sent(self) -> int:
        return int(self._ctl[_SENT])

    @property
    def stale_frames(self) -> int:
        return int(self._ctl[_STALE])

    @property
    def skipped_periods(self) -> int:
        return int(self._ctl[_SKIPPED])

    @property
    def send_errors(self) -> int:
        return int(self._ctl[_ERRORS])

    @property
    def realtime_priority(self) -> int | None:
        p = int(self._ctl[_PRIO])
        return None if p < 0 else p

    def take_sent(self) -> list[can.Message]:
        """The frames sent since the last call, rebuilt from the sent ring (send-time stamped)."""
        if self._sh is None:
            return []
        n = self.frames_sent
        lo = max(self._taken, n - self.sent_size)
        self.sent_lost += lo - self._taken
        rows = self._sh.sent[np.arange(lo, n) % self.sent_size].copy()
        self._taken = n
        return [
            self.codec.frame(v, int(c), int(hm) >> 8, int(hm) & 0xFF, float(t))
            for t, v, c, hm in rows
        ]


@contextmanager
def _attached(name: str) -> Iterator[SharedMemory]:
    """The parent's block; the parent owns it (Python 3.11 would have this process's resource
    tracker unlink it at exit, so it is unregistered here)."""
    from multiprocessing import resource_tracker

    shm = SharedMemory(name=name)
    resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]
    try:
        yield shm
    finally:
        shm.close()


def _child(name: str, spec: dict[str, Any]) -> None:
    """The sender process: attach to the shared block, open the bus, send until told."""
    from rigdaq.bus.open import open_bus, receive_nothing

    bus_cfg = BusConfig(
        spec["name"], spec["interface"], spec["channel"], int(spec["bitrate"]),
        bool(spec["fd"]), Path(spec["dbc"]),
    )  # fmt: skip
    with _attached(name) as shm:
        sh = _Shared(shm, int(spec["capacity"]), int(spec["sent_size"]))
        if spec["priority"] is not None:
            got = realtime(int(spec["priority"]))
            sh.ctl[_PRIO] = -1 if got is None else got
        codec = SetpointCodec(bus_cfg.dbc, spec["message"])
        bus = open_bus(bus_cfg)
        receive_nothing(bus)
        try:
            _loop(sh, codec, bus, 1.0 / float(spec["rate"]), int(spec["parent"]))
        finally:
            del sh
            bus.shutdown()


def _take(sh: _Shared) -> float | None:
    """The next value of the ring (its mode becomes the current mode), or None: none waiting."""
    ctl, size = sh.ctl, sh.values.size
    r = int(ctl[_READ])
    if r >= int(ctl[_WRITE]):
        return None
    value, ctl[_MODE] = float(sh.values[r % size]), int(sh.modes[r % size])
    ctl[_READ] = r + 1
    return value


def _send(sh: _Shared, codec: SetpointCodec, bus: can.BusABC, sp: Setpoint) -> bool:
    """Send one frame and log it in the sent ring; False on a send error (counted)."""
    ctl, t = sh.ctl, time.time()
    try:
        bus.send(codec.frame(*sp, timestamp=t))
    except (can.CanError, OSError):
        ctl[_ERRORS] += 1
        return False
    n = int(ctl[_SENT])
    sh.sent[n % sh.sent.shape[0]] = (t, sp.displacement, sp.counter, sp.heartbeat * 256 + sp.mode)
    ctl[_SENT] = n + 1
    return True


def _loop(sh: _Shared, codec: SetpointCodec, bus: can.BusABC, period: float, parent: int) -> None:
    """Send on the absolute schedule until told to stop, the parent dies or sends keep failing;
    the frames follow :func:`rigdaq.bus.setpoint.next_setpoint` and ``next_slot``."""
    ctl = sh.ctl
    last, errors = Setpoint(0.0, 0, 0, int(ctl[_MODE])), 0
    t0, k = time.perf_counter(), 0
    while not ctl[_STOP] and os.getppid() == parent:
        value = _take(sh)
        if value is None:
            ctl[_STALE] += 1
        last = next_setpoint(last, value, int(ctl[_MODE]))
        errors = 0 if _send(sh, codec, bus, last) else errors + 1
        if errors >= _MAX_ERRORS:
            ctl[_FAILED] = 1
            return
        k, skipped = next_slot(k, time.perf_counter() - t0, period)
        ctl[_SKIPPED] += skipped
        time.sleep(max(t0 + k * period - time.perf_counter(), MIN_SLEEP))


if __name__ == "__main__":
    _child(sys.argv[1], json.loads(sys.argv[2]))
