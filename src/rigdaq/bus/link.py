"""The real-time link to a rig: the setpoint sender process and the live acquisition, its
timeouts and its end in hold, written once for every real-time path.

The leg rig's real-time driver (:class:`rigdaq.sequence.drivers.RealtimeDriver`) and the
calibration rig's bus bench (:class:`rigdaq.calibrate.busbench.BusBench`) both run on a
:class:`RealtimeLink`:

- the setpoint sender is a process of its own fed through shared memory
  (:class:`rigdaq.bus.sender.SetpointProcess`), so no GIL holder here delays a frame; only the
  values put advance the counter and at most ``buffer`` seconds of them wait, so a stalled
  rigdaq freezes the counter within ``buffer`` while the heartbeat goes on, and an actuator in
  run mode trips on its counter watchdog; a killed rigdaq stops the heartbeat;
- the rig is heard through the acquisition (:class:`rigdaq.bus.acquire.Acquisition`); a rig
  silent for ``link_timeout`` (``start_timeout`` before the first sample; at least 25 and 60
  sample periods) fails the link with a :class:`BusError`: a rig that stopped sending produces
  no lost or incomplete samples to count, only silence;
- :meth:`RealtimeLink.close` ends the link in hold (:func:`rigdaq.bus.setpoint.closing`: an
  optional ramp to zero in stop mode, then hold frames), waits until they are out, bounded by
  a deadline, and only then stops the sender: the actuator is released, not tripped.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import can

from rigdaq.bus.acquire import AcquiredBlock, Acquisition
from rigdaq.bus.sender import SetpointProcess, open_sender
from rigdaq.bus.setpoint import Mode, closing
from rigdaq.config.can import CanConfig
from rigdaq.errors import BusError

__all__ = [
    "HORIZON",
    "LINK_TIMEOUT",
    "START_TIMEOUT",
    "RealtimeLink",
    "horizon",
]

LINK_TIMEOUT = 0.5
"""[s] without any sample from the rig before the link is reported lost."""
START_TIMEOUT = 3.0
"""[s] for the first sample to arrive (the aligner releases its first block after ~0.6 s)."""
HORIZON = 0.128
"""[s] a real-time acquisition waits this long for a missing frame (:func:`horizon`)."""
END_SLACK = 2.0
"""[s] the end in hold may take beyond 4 periods a frame before the sender is stopped anyway
(it only bounds a sender that no longer sends)."""


def horizon(config: CanConfig) -> int:
    """The aligner's horizon as a time, ``HORIZON`` (64 samples at 500 Hz): it holds the
    first sample back this long, which at 100 Hz would otherwise be 0.64 s of a short tare."""
    return max(4, min(64, round(HORIZON * config.sample_rate)))


class RealtimeLink:
    """The sender and the acquisition of one rig in real time (see the module docstring).

    Parameters
    ----------
    config : CanConfig
        The rig's CAN section (its ``setpoint`` bus must reach other processes).
    buffer : float
        [s] of setpoints that may wait in the sender (how soon a stall freezes the counter).
    link_timeout : float
        [s] of silence from the rig that fails the link.
    source : object
        Where ``config`` came from, for a ConfigError (the rig file).
    name : str
        What the rig is called in an error message (``rig``, ``calibration rig``).

    The sender is opened here and started by :meth:`start`, after the acquisition, so that
    devices hosted by rigdaq (a twin) can be started in between.
    """

    def __init__(
        self,
        config: CanConfig,
        *,
        buffer: float = 0.08,
        link_timeout: float = LINK_TIMEOUT,
        source: object = "rig file",
        name: str = "rig",
    ) -> None:
        self.config, self.name = config, name
        self.rate = config.setpoint.rate
        # a slow rig (a low sample rate) is silent for longer between samples
        self.link_timeout = max(link_timeout, 25.0 / config.sample_rate)
        self.start_timeout = max(START_TIMEOUT, 60.0 / config.sample_rate)
        self.last = 0.0
        """The last value put (where the end in hold holds)."""
        self.columns: tuple[str, ...] = ()
        self._heard = time.monotonic()
        self._started = False
        self.acquisition: Acquisition | None = None
        self.sender: SetpointProcess | None = open_sender(config, buffer, source=source)

    def start(self) -> RealtimeLink:
        """Start the acquisition, then the sender (its first frame is out on return)."""
        try:
            self.acquisition = Acquisition(self.config, horizon=horizon(self.config)).start()
            self._live(started=False).start()
        except BaseException:
            self.close()
            raise
        self._heard = time.monotonic()  # the first sample's timeout runs from here
        self.columns = self.acquisition.columns
        return self

    # --- the sender
    def _live(self, started: bool = True) -> SetpointProcess:
        sender = self.sender
        if sender is None or (started and not sender.running):
            error = sender.error if sender is not None else None
            raise BusError(f"setpoint sender stopped: {error or 'closed'}")
        return sender

    @property
    def period(self) -> float:
        """[s] between setpoint frames."""
        return 1.0 / self.rate

    @property
    def pending(self) -> int:
        """Values put and not yet sent."""
        return 0 if self.sender is None else self.sender.pending

    def put(self, value: float, mode: int) -> bool:
        """Queue one value with its mode if the sender has room (False: none, nothing queued);
        BusError once the sender stopped."""
        if self._live().put(value, mode):
            self.last = value
            return True
        return False

    def send(self, value: float, mode: int) -> float:
        """Queue one value, waiting for room (the caller is paced by the sender); the time
        [s, ``time.time()``] it is due on the bus."""
        while not self.put(value, mode):
            time.sleep(self.period / 2)
        return time.time() + self.pending / self.rate

    def sent(self) -> list[can.Message]:
        """Every frame sent since the last call (send-time stamped)."""
        return [] if self.sender is None else self.sender.take_sent()

    # --- the acquisition
    def poll(self, received: Callable[[AcquiredBlock], object] | None = None) -> AcquiredBlock:
        """What arrived since the last poll (handed to ``received`` first, so it is kept even
        when the link then fails); BusError once the acquisition stopped or the rig has been
        silent (no sample at all) for ``link_timeout`` (``start_timeout`` for the first)."""
        acq = self.acquisition
        if acq is None:
            raise BusError("acquisition closed")
        if not acq.running:
            stopped = {b.name: acq.health.bus(b.name).stopped for b in self.config.buses}
            raise BusError(f"acquisition stopped: {stopped}")
        now = time.monotonic()  # silence is measured to the poll, not past a slow consumer
        got = acq.poll()
        if received is not None:
            received(got)
        if len(got.samples):
            self._heard, self._started = now, True
            return got
        timeout = self.link_timeout if self._started else self.start_timeout
        if now - self._heard > timeout:
            raise BusError(
                f"no sample from the {self.name} for {now - self._heard:.2f} s (link timeout "
                f"{timeout:g} s): rig or emulator stopped, or the bus is down ({self.health()})"
            )
        return got

    def health(self) -> str:
        """The link health in one phrase, for an error message."""
        acq = self.acquisition
        if acq is None:
            return "acquisition closed"
        h = acq.health
        causes = ", ".join(f"{k} {v}" for k, v in h.lost_by_cause.items() if v) or "none"
        return f"frames lost {h.frames_lost}: {causes}"

    # --- the end
    def _end_in_hold(self, ramp_rate: float | None) -> None:
        """Queue the closing frames after what is queued and wait until they are out."""
        sender = self.sender
        if sender is None or not sender.running:
            return
        frames: list[tuple[float, Mode]] = closing(self.last, self.rate, ramp_rate)
        deadline = time.monotonic() + END_SLACK + 4 * len(frames) * sender.period
        queued = 0
        while queued < len(frames) and sender.running and time.monotonic() < deadline:
            if sender.put(*frames[queued]):
                queued += 1
            else:
                time.sleep(sender.period / 2)
        while sender.pending and sender.running and time.monotonic() < deadline:
            time.sleep(sender.period)
        time.sleep(sender.period)  # the last one goes out

    def close(
        self, ramp_rate: float | None = None, *, flush: bool = False
    ) -> tuple[list[can.Message], AcquiredBlock | None]:
        """End the link in hold (after a ramp to zero at ``ramp_rate`` [unit/s] in stop mode,
        where given) and stop the sender and the acquisition, whatever happens; idempotent.

        Returns the frames sent since the last :meth:`sent` and, with ``flush``, what arrived
        since the last :meth:`poll` (the last incomplete samples too), for the recorder.
        """
        sent: list[can.Message] = []
        rest: AcquiredBlock | None = None
        try:
            self._end_in_hold(ramp_rate)
        finally:
            sender, self.sender = self.sender, None
            acq, self.acquisition = self.acquisition, None
            if sender is not None:
                sent = sender.take_sent()
                sender.stop()
            if acq is not None:
                acq.stop()
                rest = acq.poll(flush=True) if flush else None
        return sent, rest
