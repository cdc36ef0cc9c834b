"""kill -9 of a real-time run and what it lost: shared by tests/record/test_crash.py and
bench/kill_loss.py (which puts this folder on ``sys.path``).

:func:`kill_once` starts ``rigdaq run SEQ --rig RIG --virtual --realtime`` in a session of
its own, waits for its first progress line (the first poll has reached the recorder: recording
has started), waits ``delay`` seconds more, notes the wall clock and SIGKILLs rigdaq (then the
rest of its session: the emulator), runs ``rigdaq recover`` on the run and returns the seconds
between the kill and the last received frame recovered. A run that ended on its own before the
kill (on a machine too busy for the real-time rig, its actuator trips and the run stops) raises
:class:`RunEnded`: nothing was killed, so nothing is measured.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
SEQUENCE = """rigdaq: sequence/1
name: kill
steps:
  - tare: {duration: 1 s}
  - signal: {name: 3-short}
"""
"""A run longer than any kill delay used: a tare, then 60 s of signal 3."""


class RunEnded(Exception):
    """The run finished its files before it could be killed (the message has its output)."""


@dataclass
class Kill:
    """One kill: ``lost_s`` = kill time - last received frame recovered [s]; ``report`` is
    ``recovery.json``; ``recover`` the exit status of ``rigdaq recover``."""

    run: Path
    delay_s: float
    lost_s: float
    frames: int
    recover: int
    report: dict[str, object]


def kill_once(out: Path, delay: float, *, rig: Path = RIG, start_timeout: float = 120.0) -> Kill:
    """Run, kill -9 ``delay`` s after recording started, recover; what was lost (see module)."""
    out.mkdir(parents=True, exist_ok=True)
    seq = out / "kill.yaml"
    seq.write_text(SEQUENCE)
    rec = out / "rec"
    argv = [sys.executable, "-m", "rigdaq.cli", "run", str(seq), "--rig", str(rig)]
    argv += ["--virtual", "--realtime", "--out", str(rec)]
    child = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
        start_new_session=True,
    )
    assert child.stdout is not None
    lines: list[str] = []
    try:
        deadline = time.monotonic() + start_timeout
        while time.monotonic() < deadline:
            line = child.stdout.readline()
            if not line:
                raise AssertionError(f"rigdaq run ended before recording: {''.join(lines)}")
            lines.append(line)
            if line.startswith("step "):
                break
        else:
            raise AssertionError("rigdaq run did not start recording")
        time.sleep(delay)
        killed_ns = time.time_ns()
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=30)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(child.pid, signal.SIGKILL)  # the emulator, the setpoint sender
        lines += child.stdout.readlines()
        child.stdout.close()
    (run_dir,) = {p.parent for p in rec.glob("*/run.mcap*")}
    if (run_dir / "run.mcap").exists():
        raise RunEnded("".join(lines))
    done = subprocess.run(
        [sys.executable, "-m", "rigdaq.cli", "recover", str(run_dir)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    report = json.loads((run_dir / "recovery.json").read_text())
    last = report["last_frame_ns"]["/can/rig/rx"]
    return Kill(
        run_dir,
        delay,
        (killed_ns - last) / 1e9,
        report["frames"]["/can/rig/rx"],
        done.returncode,
        report,
    )
