"""The driver contract (issue 10): what every way of moving the actuator must do, run over the
stepped driver, the real-time driver on the virtual bus and the real-time driver against
``rigdaq emulate`` in another process (``udp_multicast`` on the host, SocketCAN vcan0 in the VM).

Helpers only; the test modules (tests/sequence/test_contract.py, tests/socketcan/
test_contract_vcan.py) hold the tests.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Self

import yaml

from rigdaq.config import load_rig
from rigdaq.config.rig import Rig
from rigdaq.config.sequence import SequenceConfig, load_sequence
from rigdaq.devices import Driver
from rigdaq.sequence.drivers import RealtimeDriver
from rigdaq.sim.drivers import SteppedDriver, realtime_driver
from rigdaq.sim.hosted import EmulatorProcess

from . import processes

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
_ids = itertools.count()

HOST_SCALE = 10.0
"""The simulated actuator's watchdog timeouts on the host's real-time links, in multiples of the
real ones (heartbeat 0.5 s, counter 1 s): the test machine is shared by several suites and VMs
at once (load averages of 5-12 on 2 cores), where a runner of normal priority is held off for
more than the real 80 + 100 ms now and then. The trips themselves are what is tested; the
real timeouts and the deadline under load are measured in bench/bench_sender_load.py and
tests/sequence/test_realtime_driver.py."""

EMULATED_RATE = 50.0
"""[Hz] sample clock and setpoint rate of the emulated link: 7 frames a sample in both
processes and a UDP socket buffer of about 280 datagrams leave a 500 Hz emulator short of real
time beside a loaded test machine (late blocks, datagrams dropped while the receiver waits for
a core); at 50 Hz (350 frames/s) the buffer holds 0.8 s of frames."""

RAMPS = [
    {"tare": {"duration": "1 s"}},
    {"ramp": {"position": "-20 mm", "duration": "1.5 s"}},
    {"ramp": {"position": "0 mm", "duration": "1.5 s"}},
]

SINE_LIBRARY = {
    "version": 1,
    "sample_rate": 200.0,
    "signals": {
        "e2e-sine": {
            "kind": "sine",
            "quantity": "displacement",
            "description": "1 Hz sine -19 +- 14 mm, 4 cycles (end-to-end tests)",
            "frequency": 1.0,
            "offset": -0.019,
            "amplitude": 0.014,
            "cycles": 4,
            "taper": 1.0,
        },
        "e2e-sine-slow": {
            "kind": "sine",
            "quantity": "displacement",
            "description": "0.2 Hz sine -19 +- 14 mm, 3 cycles (50 samples a cycle at 10 Hz)",
            "frequency": 0.2,
            "offset": -0.019,
            "amplitude": 0.014,
            "cycles": 3,
            "taper": 2.5,
        },
    },
}


def rig_file(
    tmp: Path,
    interface: str,
    channel: str,
    rate: float = 500.0,
    watchdog_scale: float = 1.0,
    heartbeat_scale: float | None = None,
    *,
    source: Path = RIG,
    bus_options: dict[str, object] | None = None,
) -> Path:
    """A copy of the spring-only rig file (or ``source``) on ``interface`` / ``channel`` at
    ``rate`` [Hz] (sample clock and setpoints), with absolute paths so it can live anywhere;
    its simulated actuator's watchdog timeouts are ``watchdog_scale`` times the real ones (the
    heartbeat's ``heartbeat_scale`` times, where given); ``bus_options`` more keys of each bus
    (``produce_sync``)."""
    d = yaml.safe_load(source.read_text())
    here = source.parent
    d["simulation"] = str((here / d["simulation"]).resolve())
    beat = watchdog_scale if heartbeat_scale is None else heartbeat_scale
    if (watchdog_scale, beat) != (1.0, 1.0):
        sim = yaml.safe_load(Path(d["simulation"]).read_text())
        sim["actuator"]["heartbeat_timeout"] = f"{50 * beat:g} ms"
        sim["actuator"]["counter_timeout"] = f"{100 * watchdog_scale:g} ms"
        d["simulation"] = str(tmp / f"sim-{next(_ids)}.yaml")
        Path(d["simulation"]).write_text(yaml.safe_dump(sim, sort_keys=False))
    d["calibration_dir"] = str((here / d["calibration_dir"]).resolve())
    d["can"]["sample_rate"] = f"{rate:g} Hz"
    d["can"]["setpoint"]["rate"] = f"{rate:g} Hz"
    for bus in d["can"]["buses"].values():
        bus.update(interface=interface, channel=channel, dbc=str((here / bus["dbc"]).resolve()))
        bus.update(bus_options or {})
        for node in (bus.get("canopen") or {}).get("nodes", {}).values():
            node["eds"] = str((here / node["eds"]).resolve())
    p = tmp / f"rig-{interface}-{next(_ids)}.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


def sequence(tmp: Path, steps: list[dict[str, object]] = RAMPS) -> Path:
    p = tmp / f"seq-{next(_ids)}.yaml"
    p.write_text(yaml.safe_dump({"rigdaq": "sequence/1", "name": "contract", "steps": steps}))
    return p


def signals_file(tmp: Path) -> Path:
    p = tmp / "signals.yaml"
    p.write_text(yaml.safe_dump(SINE_LIBRARY, sort_keys=False))
    return p


def udp_channel() -> str:
    """A multicast group of its own for one test (python-can's ``udp_multicast``)."""
    n = (os.getpid() * 7 + next(_ids)) % 250 + 1
    return f"239.74.{(os.getpid() % 200) + 1}.{n}"


class Proc:
    """A rigdaq command in its own process; its output lines are collected as they come.

    A context manager: the process is ended on the way out (:meth:`end`), whatever happened.
    """

    def __init__(self, *argv: str) -> None:
        self.proc = processes.start(
            [sys.executable, "-m", "rigdaq.cli", *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.end()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if text in line:
                    return line
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.02)
        raise AssertionError(f"never said {text!r}: {self.lines}")

    def end(self, grace: float = 20.0) -> int:
        """SIGTERM unless it has ended, SIGKILL after ``grace`` [s]; reaped, its output read
        to the end, its pipe closed. The exit status. Safe to call again."""
        try:
            processes.reap(self.proc, grace)
            self._reader.join(5)
        finally:
            processes.end(self.proc)
        return self.proc.returncode

    def _reap(self, timeout: float) -> int:
        try:
            self.proc.wait(timeout)
        finally:
            self.end()
        return self.proc.returncode

    def kill(self) -> None:
        """kill -9."""
        self.proc.kill()
        self._reap(10)

    def interrupt(self, timeout: float = 60.0) -> int:
        """SIGINT (Ctrl-C), then the exit status."""
        self.proc.send_signal(signal.SIGINT)
        return self._reap(timeout)

    def stop(self, timeout: float = 20.0) -> str:
        """SIGTERM, then the last line (the emulator's summary)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        self._reap(timeout)
        return self.lines[-1] if self.lines else ""


class Emulated(Proc):
    """``rigdaq emulate`` in its own process, once its clock runs (ended again when it does not
    start)."""

    def __init__(self, rig: Path, *extra: str, timeout: float = 300.0) -> None:
        # the timeout only bounds a hang: in the VM the imports alone take a minute
        super().__init__("emulate", str(rig), *extra)
        try:
            self.wait_for(" Hz (SIGUSR1", timeout)
        except BaseException:
            self.end()
            raise

    def trips(self) -> list[str]:
        return [ln for ln in self.lines if "actuator tripped" in ln]


class Link:
    """One way of moving the actuator: ``stepped``, ``realtime`` (virtual bus) or ``emulated``.

    ``trips()`` lists the actuator's trips as the actuator saw them; ``kill_rig()`` makes the
    rig fall silent (the emulator killed, or the virtual rig's clock stopped); ``emulate`` are
    more ``rigdaq emulate`` arguments (faults). A context manager: :meth:`close` on the way out.
    """

    def __init__(
        self,
        kind: str,
        tmp: Path,
        interface: str = "udp_multicast",
        *emulate: str,
        rate: float = EMULATED_RATE,
        watchdog_scale: float = HOST_SCALE,
    ) -> None:
        self.scale, self.tmp = watchdog_scale, tmp
        self.kind = kind
        self.emulator: Emulated | None = None
        self.driver: Driver | None = None
        self.sim: EmulatorProcess | None = None
        if kind == "emulated":
            channel = udp_channel() if interface == "udp_multicast" else "vcan0"
            self.rig_path = rig_file(tmp, interface, channel, rate, watchdog_scale)
            self.emulator = Emulated(self.rig_path, *emulate)
        else:
            self.rig_path = RIG
        self.rig: Rig = load_rig(self.rig_path)

    def open(self) -> Driver:
        channel = f"contract-{os.getpid()}-{next(_ids)}"
        self.close_driver()
        if self.kind == "stepped":
            self.driver = SteppedDriver(self.rig, channel=channel)
        elif self.kind == "realtime":
            rig = load_rig(rig_file(self.tmp, "virtual", "rigdaq", watchdog_scale=self.scale))
            self.driver = realtime_driver(rig, channel=channel)
        else:
            self.driver = RealtimeDriver(self.rig)
        self.sim = getattr(self.driver, "twin", None)
        return self.driver

    def trips(self) -> list[str]:
        if self.emulator is not None:
            return self.emulator.trips()
        servo = self.sim.servo if self.sim is not None else None
        return [] if servo is None or not servo.trips else [str(servo.last_trip_reason)]

    def kill_rig(self) -> None:
        if self.emulator is not None:
            self.emulator.kill()
        elif self.sim is not None:
            self.sim.close()

    def close_driver(self) -> None:
        driver, self.driver = self.driver, None
        if driver is not None:
            driver.close()

    def close(self) -> None:
        try:
            self.close_driver()
        finally:
            if self.emulator is not None:
                self.emulator.stop()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def load(path: Path) -> SequenceConfig:
    return load_sequence(path)
