"""The sample clock and fault scheduler both simulated rigs share.

The leg rig's twin (:class:`rigdaq.sim.rig.VirtualRig`) and the calibration rig's
(:class:`rigdaq.sim.calrig.CalibrationRigSim`) are each a :class:`ClockedRig`: stepped as fast
as possible on simulated time (``step``), or in real time (:meth:`ClockedRig.start`: a thread
of its own advances the rig by the samples due on the monotonic clock, a block of
``block_period`` at a time, at most 50 blocks to catch up, counting ``late_blocks``; with
``SCHED_FIFO`` at a priority where the OS permits). Link faults (:mod:`rigdaq.sim.faults`) are
scheduled by sample number of this clock and applied to each sample's frames as they are sent;
:meth:`ClockedRig.inject_from_now` reads the clock and schedules in one step. Frames are sent
as a real node sends them: a full transmit queue is waited out, not dropped.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

import can

from rigdaq.errors import BusError
from rigdaq.sim.faults import Fault, FaultInjector, FaultLog

SEND_RETRIES = 200
"""Tries at 1 ms apart before a full transmit queue is an error."""


class ClockedRig:
    """A simulated rig on a python-can bus, on its sample clock (see the module docstring).

    A subclass sets :attr:`faults` (the :class:`FaultInjector` of its frames), implements
    ``_advance_due(n)`` (simulate and send ``n`` samples in real time) and may override
    :meth:`_realtime` (the real-time loop; default: blocks on the monotonic clock) and
    :meth:`_warm_up` (what to do before the clock starts).
    """

    what = "simulated rig"
    """The rig's name in errors."""
    thread_name = "rigdaq-simulated-rig"
    faults: FaultInjector

    def __init__(
        self,
        bus: can.BusABC,
        sample_rate: float,
        start_time: float | None = None,
        block_period: float = 0.01,
        clock_drift: float = 0.0,
    ) -> None:
        if not sample_rate > 0:
            raise ValueError(f"sample_rate must be > 0 Hz, got {sample_rate}")
        if not abs(clock_drift) < 1e5:
            raise ValueError(f"clock_drift must be within +-1e5 ppm, got {clock_drift}")
        self.bus = bus
        self.sample_rate = float(sample_rate)
        self.period = (1.0 + clock_drift * 1e-6) / self.sample_rate
        self.sample = 0
        self.start_time = time.time() if start_time is None else float(start_time)
        self.block_period = float(block_period)
        self.frames_sent = 0
        self.late_blocks = 0
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def fault_log(self) -> FaultLog:
        """What the fault injector has done so far."""
        return self.faults.log

    def inject(self, fault: Fault) -> None:
        """Schedule a fault (its sample numbers count from the rig's sample 0)."""
        with self._lock:
            self.faults.add(fault)

    def inject_from_now(self, build: Callable[[int], Iterable[Fault]]) -> None:
        """Schedule the faults ``build(sample)``, counted from the next sample to simulate: read
        and scheduled in one step, or a block simulated in between would miss them."""
        with self._lock:
            for fault in build(self.sample):
                self.faults.add(fault)

    def _stepped(self) -> None:
        """Refuse to step a rig whose clock runs in real time."""
        if self._thread is not None:
            raise RuntimeError(f"the {self.what} runs in real time; stop() it before step()")

    def start(self, priority: int | None = None) -> None:
        """Run the sample clock in a thread at the sample rate (real-time mode), with
        ``SCHED_FIFO`` at ``priority`` where the OS permits (``rigdaq emulate``)."""
        if self._thread is not None:
            return
        self._warm_up()
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._run, args=(priority,), name=self.thread_name, daemon=True
        )
        self._thread.start()

    def stop(self) -> None:
        """Stop the real-time thread (safe to call twice); re-raises an error it died of."""
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            thread.join()
        if self.error is not None:
            err, self.error = self.error, None
            raise BusError(f"{self.what} stopped: {err}") from err

    @property
    def running(self) -> bool:
        """True while the real-time thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def _warm_up(self) -> None:
        """Before the clock starts (nothing by default)."""

    def _run(self, priority: int | None) -> None:
        if priority is not None:
            from rigdaq.bus.setpoint import realtime

            realtime(priority)
        try:
            self._realtime()
        except (can.CanError, BusError, OSError) as exc:
            self.error = exc

    def _realtime(self) -> None:
        self._run_blocks(whole=False)

    def _advance_due(self, n: int) -> object:
        raise NotImplementedError

    def _run_blocks(self, whole: bool) -> None:
        """Advance by the samples due on the monotonic clock, a block of ``block_period`` at a
        time (at most 50 blocks at once to catch up): once one sample is due, or once a
        ``whole`` block is."""
        dt = self.period
        block = max(1, round(self.block_period * self.sample_rate))
        min_due = block if whole else 1
        t0 = time.monotonic() - self.sample * dt
        self.start_time = time.time() - self.sample * dt
        while not self._stop.is_set():
            due = int((time.monotonic() - t0) / dt) + 1 - self.sample
            if due >= min_due:
                if due > 2 * block:
                    self.late_blocks += 1
                self._advance_due(min(due, 50 * block))
            wait = t0 + (self.sample + block - 1) * dt - time.monotonic()
            if wait > 0:
                self._stop.wait(wait)

    def _send_one(self, msg: can.Message) -> None:
        for _ in range(SEND_RETRIES):
            try:
                self.bus.send(msg, timeout=0.1)
            except can.CanOperationError:
                # a full transmit queue (SocketCAN ENOBUFS): a real node would wait its turn
                time.sleep(0.001)
                continue
            self.frames_sent += 1
            return
        raise BusError(f"{self.what}: cannot send 0x{msg.arbitration_id:X}: transmit queue full")
