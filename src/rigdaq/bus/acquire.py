"""Live acquisition: one receive thread per bus into a bounded ring, bus-off recovery, polling.

Design around python-can's traps (docs/bus.md):

- No ``can.Notifier``: one exception in any listener kills its thread for all listeners. Each
  bus gets its own thread calling ``bus.recv`` in a loop that catches python-can's errors,
  records them in the link-health record and either reopens the bus or stops with a reason.
- The receive thread never waits for the consumer: frames go into a bounded
  :class:`~rigdaq.bus.ring.FrameRing` (a :class:`~rigdaq.bus.ring.BlockRing` of blocks);
  when it is full the new frame is dropped and counted (``BusHealth.buffer_full``), never
  hidden. (The ``virtual`` interface's own queue never drops, so this is the only place such a
  loss can appear in tests.)
- ``bus.state`` says ACTIVE on SocketCAN whatever happens, so bus-off is taken from error
  frames (class bit CAN_ERR_BUSOFF); the bus is then shut down and opened again (up to
  ``max_reopen`` tries); if that fails the thread stops and ``BusHealth.stopped`` says why.
- On SocketCAN the receive buffer is raised and kernel drops are read (see :mod:`.open`).
- A bus with CANopen nodes gets a :class:`~rigdaq.bus.canopen.CanopenMaster`: TPDO mapping
  checked by SDO and NMT start before the first SYNC, heartbeat and EMCY into link health
  (checked on every poll), NMT back to PRE-OPERATIONAL at stop.
- On SocketCAN (the default opener) the receive thread reads the raw CAN socket in batches
  straight into frame arrays (:mod:`.rawcan`), without one python-can Message per frame; the
  kernel's drop count then comes with the frames too (``SO_RXQ_OVFL``).
- A bus whose rig file says ``produce_sync: SYNC`` gets SYNC frames at the sample rate from a
  bus of their own (python-can's periodic send: the kernel's broadcast manager on SocketCAN,
  exact timing, no data to go stale), so the receive thread sees them like any node's.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import can
import numpy as np

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.canopen import CanopenMaster
from rigdaq.bus.health import BusHealth, LinkHealth
from rigdaq.bus.open import DEFAULT_RCVBUF, kernel_drops, open_bus, tune_socket
from rigdaq.bus.rawcan import RawCanReader
from rigdaq.bus.ring import BlockRing, FrameRing
from rigdaq.bus.samples import SampleDecoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config.can import BusConfig, CanConfig
from rigdaq.errors import BusError

__all__ = ["AcquiredBlock", "Acquisition"]

Opener = Callable[[BusConfig], can.BusABC]
_DROP_POLL_S = 0.5
#: [s] the raw SocketCAN receive loop waits after a read that emptied the socket, so that a
#: wakeup takes many frames (at most 500 wakeups a second; that much added latency).
RAW_LINGER_S = 0.002


class _Receiver:
    """The receive loop of one bus, in its own thread."""

    def __init__(
        self,
        cfg: BusConfig,
        opener: Opener,
        health: LinkHealth,
        ring: FrameRing | BlockRing,
        *,
        recv_timeout: float,
        max_reopen: int,
        reopen_delay: float,
        rcvbuf: int,
        raw: bool = False,
    ) -> None:
        self.cfg, self.opener, self.health, self.ring = cfg, opener, health, ring
        self.h: BusHealth = health.bus(cfg.name)
        self.recv_timeout, self.max_reopen, self.reopen_delay = (
            recv_timeout,
            max_reopen,
            reopen_delay,
        )
        self.rcvbuf, self.raw = rcvbuf, raw
        self.stop_event = threading.Event()
        self.bus: can.BusABC | RawCanReader | None = None
        self._drops_base = 0
        self._drops_before = 0
        self._next_drop_poll = 0.0
        self.thread = threading.Thread(target=self._run, name=f"rigdaq-rx-{cfg.name}", daemon=True)

    def open(self) -> None:
        """Open the bus (errors surface in the caller's thread) and tune its socket."""
        self.bus = self._open_raw() if self.raw else self.opener(self.cfg)
        info = tune_socket(self.bus, self.rcvbuf)
        self.h.rcvbuf_bytes = info.rcvbuf_bytes
        drops = kernel_drops(self.bus)
        if drops is None and isinstance(self.bus, RawCanReader):
            drops = self.bus.drops  # SO_RXQ_OVFL, where SO_MEMINFO is not read
        if drops is None:
            self.h.kernel_drops_note = "interface exposes no socket drop count"
        else:
            self._drops_before, self._drops_base = self.h.kernel_drops or 0, drops
            self.h.kernel_drops = self._drops_before
            self.h.kernel_drops_note = info.note

    def _open_raw(self) -> RawCanReader:
        try:
            return RawCanReader.open(self.cfg.channel, fd=self.cfg.fd)
        except OSError as exc:
            raise BusError(
                f"cannot open bus {self.cfg.name!r} (socketcan:{self.cfg.channel}): {exc}"
            ) from exc

    def _poll_drops(self) -> None:
        now = time.monotonic()
        if self.bus is None or now < self._next_drop_poll:
            return
        self._next_drop_poll = now + _DROP_POLL_S
        drops = kernel_drops(self.bus)
        if isinstance(self.bus, RawCanReader):
            drops = max(drops or 0, self.bus.drops)
        if drops is not None:
            self.h.kernel_drops = self._drops_before + drops - self._drops_base

    def _run(self) -> None:
        while not self.stop_event.is_set() and self.bus is not None:
            try:
                if isinstance(self.bus, RawCanReader):
                    self._receive_block(self.bus)
                    continue
                msg = self.bus.recv(self.recv_timeout)
            except (can.CanError, OSError, ValueError) as exc:
                self.h.receive_errors += 1
                self.h.last_error = f"{type(exc).__name__}: {exc}"
                self._reopen(f"receive error ({self.h.last_error})")
                continue
            self._poll_drops()
            if msg is not None:
                self._handle(msg)
        self._close()

    def _receive_block(self, reader: RawCanReader) -> None:
        block = reader.recv_block(self.recv_timeout)
        self._poll_drops()
        if block is None:
            return
        self._handle_block(block)
        if len(block) < reader.batch:
            self.stop_event.wait(RAW_LINGER_S)

    def _handle_block(self, block: Frames) -> None:
        assert isinstance(self.ring, BlockRing)
        self.h.frames += len(block)
        kept = self.ring.put(block)
        if kept < len(block):
            ext = block.is_extended[kept:].astype(np.int64) << 32
            ids = block.id[kept:].astype(np.int64) | ext
            keys, counts = np.unique(ids, return_counts=True)
            for key, n in zip(keys.tolist(), counts.tolist(), strict=True):
                self.health.count_ring_drop(self.cfg.name, key & 0xFFFFFFFF, key > 0xFFFFFFFF, n)
        busoff = False
        for i in np.flatnonzero(block.is_error).tolist():
            data = block.data[i, : block.dlc[i]].tobytes()
            busoff |= self.health.count_error_frame(self.cfg.name, int(block.id[i]), data)
        if busoff:
            self._reopen("bus-off")

    def _handle(self, msg: can.Message) -> None:
        assert isinstance(self.ring, FrameRing)
        self.h.frames += 1
        if not self.ring.put(msg):
            self.health.count_ring_drop(self.cfg.name, msg.arbitration_id, msg.is_extended_id)
        if msg.is_error_frame and self.health.count_error_frame(
            self.cfg.name, msg.arbitration_id, msg.data
        ):
            self._reopen("bus-off")

    def _reopen(self, why: str) -> None:
        self._poll_drops()
        self._close()
        err: Exception | None = None
        for _ in range(self.max_reopen):
            if self.stop_event.wait(self.reopen_delay):
                return
            try:
                self.open()
            except BusError as exc:
                err = exc
                continue
            self.h.reopen_count += 1
            return
        self.h.stopped = f"{why} on bus {self.cfg.name!r}; reopen failed {self.max_reopen}x: {err}"

    def _close(self) -> None:
        bus, self.bus = self.bus, None
        if bus is not None:
            bus.shutdown()


class _SyncProducer:
    """SYNC frames (the rig file's ``produce_sync`` message) at the sample rate on one bus."""

    def __init__(self, cfg: BusConfig, opener: Opener, rate: float) -> None:
        layout = cfg.codec().resolve(cfg.produce_sync)
        self.msg = can.Message(
            arbitration_id=layout.frame_id,
            is_extended_id=layout.is_extended,
            data=bytes(layout.length),
        )
        self.cfg, self.opener, self.period = cfg, opener, 1.0 / rate
        self.bus: can.BusABC | None = None
        self.task: can.broadcastmanager.CyclicSendTaskABC | None = None

    def start(self) -> None:
        self.bus = self.opener(self.cfg)
        try:
            self.task = self.bus.send_periodic(self.msg, self.period)
        except can.CanError as exc:
            self.stop()
            raise BusError(f"cannot send SYNC on bus {self.cfg.name!r}: {exc}") from exc

    def stop(self) -> None:
        task, self.task = self.task, None
        if task is not None:
            task.stop()
        bus, self.bus = self.bus, None
        if bus is not None:
            bus.shutdown()


@dataclass(frozen=True)
class AcquiredBlock:
    """What one poll returns: the raw frames of each bus (for the recorder) and the samples."""

    frames: Mapping[str, Frames]
    samples: SampleBlock


class Acquisition:
    """Acquire every bus of a CAN section: receive threads, bounded rings, decoding on poll.

    Parameters
    ----------
    config : CanConfig
        The rig's CAN section.
    ring_capacity : int
        Frames each bus's ring holds before counting loss (65,536 = 8 s at 8,000 frames/s).
    horizon : int
        Samples to wait for a missing frame before emitting a sample incomplete.
    opener : callable
        ``BusConfig -> can.BusABC``; :func:`~rigdaq.bus.open.open_bus` by default.
    max_reopen, reopen_delay : int, float
        Reopen tries after bus-off or a receive error, and the wait [s] before each.
    recv_timeout : float
        [s] the receive loop's ``recv`` timeout (how fast it sees ``stop``).
    rcvbuf : int
        SocketCAN receive buffer to ask for [bytes].
    arrival_hints : bool
        Unwrap long counter gaps by arrival time (:class:`~rigdaq.bus.samples.SampleDecoder`);
        off for a stepped virtual rig.
    raw_socketcan : bool
        Receive ``socketcan`` buses with the batch raw-socket reader (:mod:`.rawcan`) when the
        default opener is used; False keeps python-can's ``recv`` (for comparison).

    Notes
    -----
    The consumer calls :meth:`poll` from its own thread, as often as it likes; a consumer that
    does not keep up shows as ``buffer_full`` loss in :attr:`health`, never as a blocked
    receive thread. ``start``/``stop`` (or ``with``) manage threads and buses; ``stop`` is safe
    to call twice.
    """

    def __init__(
        self,
        config: CanConfig,
        *,
        ring_capacity: int = 65536,
        horizon: int = 64,
        opener: Opener = open_bus,
        max_reopen: int = 3,
        reopen_delay: float = 0.1,
        recv_timeout: float = 0.05,
        rcvbuf: int = DEFAULT_RCVBUF,
        arrival_hints: bool = True,
        raw_socketcan: bool = True,
    ) -> None:
        self.config = config
        self.health = LinkHealth(tuple(b.name for b in config.buses))
        self.decoder = SampleDecoder(
            config, horizon=horizon, health=self.health, arrival_hints=arrival_hints
        )
        raw = {
            b.name: raw_socketcan and opener is open_bus and b.interface == "socketcan"
            for b in config.buses
        }
        self.rings: dict[str, FrameRing | BlockRing] = {
            b.name: BlockRing(ring_capacity) if raw[b.name] else FrameRing(ring_capacity)
            for b in config.buses
        }
        opts: dict[str, Any] = {
            "recv_timeout": recv_timeout,
            "max_reopen": max_reopen,
            "reopen_delay": reopen_delay,
            "rcvbuf": rcvbuf,
        }
        self._rx = {
            b.name: _Receiver(b, opener, self.health, self.rings[b.name], raw=raw[b.name], **opts)
            for b in config.buses
        }
        self._width = {b.name: 64 if b.fd else 8 for b in config.buses}
        self._sync = [
            _SyncProducer(b, opener, config.sample_rate) for b in config.buses if b.produce_sync
        ]
        self._canopen = [CanopenMaster(b, opener, self.health) for b in config.buses if b.canopen]
        self._started = False

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names of the samples :meth:`poll` returns."""
        return self.decoder.columns

    def start(self) -> Acquisition:
        """Open every bus and start its receive thread (BusError if one cannot be opened)."""
        if self._started:
            return self
        try:
            # CANopen nodes first: each is OPERATIONAL before a frame is received, so no sample
            # falls between two nodes' NMT starts (one node's TPDOs there, not the other's)
            for master in self._canopen:
                master.start()
            for rx in self._rx.values():
                rx.open()
            for sync in self._sync:
                sync.start()
        except BusError:
            for sync in self._sync:
                sync.stop()
            for master in self._canopen:
                master.stop()
            for rx in self._rx.values():
                rx._close()
            raise
        for rx in self._rx.values():
            rx.thread.start()
        self._started = True
        return self

    @property
    def threads(self) -> dict[str, threading.Thread]:
        """The receive thread of each bus (for monitoring, e.g. per-thread CPU time)."""
        return {n: rx.thread for n, rx in self._rx.items()}

    @property
    def running(self) -> bool:
        """True while every receive thread is alive."""
        return self._started and all(rx.thread.is_alive() for rx in self._rx.values())

    def poll(self, max_frames: int | None = None, *, flush: bool = False) -> AcquiredBlock:
        """Take the frames waiting on every bus, decode and align them.

        ``flush`` emits every pending sample, complete or not (use at the end).
        """
        for master in self._canopen:
            master.check()
        frames = {n: r.block(max_frames, self._width[n]) for n, r in self.rings.items()}
        return AcquiredBlock(frames, self.decoder.process(frames, flush=flush))

    def stop(self) -> None:
        """Stop the SYNC producers, the CANopen nodes (NMT), the receive threads, shut the
        buses down (idempotent)."""
        for sync in self._sync:
            sync.stop()
        for master in self._canopen:
            master.stop()
        for rx in self._rx.values():
            rx.stop_event.set()
        for rx in self._rx.values():
            if rx.thread.is_alive():
                rx.thread.join()
            rx._close()

    def __enter__(self) -> Acquisition:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
