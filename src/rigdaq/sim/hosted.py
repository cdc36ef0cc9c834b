"""The virtual rig in a process of its own: ``rigdaq emulate`` started and watched by rigdaq.

:class:`EmulatorProcess` is the :class:`rigdaq.devices.Twin` of the real-time virtual rig
(``rigdaq monitor --virtual``, ``rigdaq run --virtual --realtime``): the rig's devices run in a
separate interpreter, on their own real-time clock (``SCHED_FIFO`` where permitted), on a bus
that reaches other processes, exactly as hardware or a rehearsal against ``rigdaq emulate``
would. Nothing rigdaq's own process does (a GIL holder, a full garbage collection, a slow
display) can delay the rig's clock or its watchdogs. What the actuator does is read from the
emulator's event lines (:class:`EmulatedActuator`).
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable
from pathlib import Path

from rigdaq.config.truth import ActuatorTruth
from rigdaq.errors import BusError

__all__ = ["EmulatedActuator", "EmulatorProcess"]

STARTED = " Hz (SIGUSR1"
"""What the emulator's first line says once its bus is open (its clock starts next)."""
_TRIP = re.compile(r"actuator tripped \((\w+) watchdog\)")


class EmulatedActuator:
    """The emulated actuator as its event lines tell it (an :class:`rigdaq.devices.Actuator`;
    position and mode are known only from its ACTUATOR_FB frames, so they are not here)."""

    def __init__(self, params: ActuatorTruth, lines: list[str]) -> None:
        self.params = params
        self._lines = lines

    def _events(self) -> list[str]:
        """Its trip, re-arm and release lines, in order (not the summary)."""
        marks = ("actuator tripped (", "actuator re-armed", "actuator released")
        return [ln for ln in list(self._lines) if any(m in ln for m in marks)]

    @property
    def trips(self) -> int:
        return sum(1 for ln in self._events() if _TRIP.search(ln))

    @property
    def last_trip_reason(self) -> str | None:
        found = [m.group(1) for ln in self._events() if (m := _TRIP.search(ln))]
        return found[-1] if found else None

    @property
    def tripped(self) -> bool:
        """Tripped and not re-armed since."""
        for ln in reversed(self._events()):
            if _TRIP.search(ln):
                return True
            if "re-armed" in ln:
                return False
        return False

    @property
    def released(self) -> bool:
        """The link fell silent in hold (the last thing it did)."""
        events = self._events()
        return bool(events) and "released" in events[-1]


class EmulatorProcess:
    """``rigdaq emulate RIG --interface I --channel C [--fault SPEC ...]`` as a child process.

    Parameters
    ----------
    rig : path
        The rig file (its ``simulation`` truth is emulated).
    interface, channel : str
        The bus (one that reaches other processes: ``udp_multicast``, ``socketcan``, ...).
    faults : iterable of str
        ``--fault`` specs (:func:`rigdaq.sim.emulator.parse_fault`).
    actuator : ActuatorTruth
        The emulated actuator's parameters (its watchdog timeouts, for messages).
    start_timeout : float
        [s] for its bus to open (only bounds a hang: under CPU emulation the imports take a
        minute).
    """

    def __init__(
        self,
        rig: str | Path,
        *,
        interface: str,
        channel: str,
        actuator: ActuatorTruth,
        faults: Iterable[str] = (),
        start_timeout: float = 300.0,
    ) -> None:
        self.argv = [
            sys.executable, "-m", "rigdaq.cli", "emulate", str(rig),
            "--interface", interface, "--channel", channel,
            *[a for f in faults for a in ("--fault", f)],
        ]  # fmt: skip
        self.lines: list[str] = []
        self.servo = EmulatedActuator(actuator, self.lines)
        self.start_timeout = start_timeout
        self._proc: subprocess.Popen[str] | None = None
        self._reader: threading.Thread | None = None

    def start(self) -> None:
        """Start the emulator and wait until its bus is open."""
        self._proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self._reader = threading.Thread(target=self._read, name="rigdaq-emulator", daemon=True)
        self._reader.start()
        deadline = time.monotonic() + self.start_timeout
        while not any(STARTED in ln for ln in list(self.lines)):
            if self._proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                said = "; ".join(self.lines[-3:]) or "nothing"
                raise BusError(f"the virtual rig (rigdaq emulate) did not start: {said}")
            time.sleep(0.01)

    def _read(self) -> None:
        proc = self._proc
        if proc is None or proc.stdout is None:
            return
        for line in proc.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    @property
    def summary(self) -> str | None:
        """The emulator's closing summary (samples, frames, late blocks, trips, faults)."""
        done = [ln for ln in list(self.lines) if " samples (" in ln and "frames sent" in ln]
        return done[-1] if done else None

    def close(self) -> None:
        """End the emulator (SIGTERM: it prints its summary) and reap it; idempotent.

        A link that ended in hold is given the time to be seen released (its heartbeat
        timeout and a margin) first, so the record says how it ended."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        deadline = time.monotonic() + 3 * self.servo.params.heartbeat_timeout + 0.1
        while proc.poll() is None and not self.servo.released and time.monotonic() < deadline:
            time.sleep(0.01)
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if self._reader is not None:
            self._reader.join(5.0)
        if proc.stdout is not None:
            proc.stdout.close()
