"""Shared by the CANopen tests: rigs/amp-canopen.yaml written elsewhere with some keys changed."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from rigdaq.bus.acquire import Acquisition
from rigdaq.config import load_rig
from rigdaq.config.can import on_channel
from rigdaq.config.rig import Rig
from rigdaq.sim.canopen_node import pattern

from . import processes

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "rigs" / "amp-canopen.yaml"
EDS = ROOT / "rigs" / "amp404.eds"
#: the heartbeat of both nodes at 50 ms, lost after 0.5 s (a short wait for a test)
FAST_HEARTBEAT = {
    "heartbeat: 100 ms, heartbeat_timeout: 1 s}\n": "heartbeat: 50 ms, heartbeat_timeout: 0.5 s}\n"
}


def rig_text(**replace: str) -> str:
    """rigs/amp-canopen.yaml with absolute paths and each ``old -> new`` of ``replace``."""
    text = RIG.read_text()
    for old, new in {
        "simulation: sim/": f"simulation: {ROOT}/rigs/sim/",
        "calibration_dir: ../calibration": f"calibration_dir: {ROOT}/calibration",
        "dbc: amp-canopen.dbc": f"dbc: {ROOT}/rigs/amp-canopen.dbc",
        "eds: amp404.eds": f"eds: {ROOT}/rigs/amp404.eds",
        **replace,
    }.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def write_rig(base: Path, **replace: str) -> Rig:
    """:func:`rig_text` written to ``base/rig.yaml`` and loaded."""
    path = base / "rig.yaml"
    path.write_text(rig_text(**replace))
    return load_rig(path)


def _lines(proc: subprocess.Popen[str], out: list[str]) -> None:
    assert proc.stdout is not None
    for line in proc.stdout:
        out.append(line.rstrip("\n"))


def _wait_for(out: list[str], text: str, proc: subprocess.Popen[str], hang: float) -> None:
    deadline = time.monotonic() + hang
    while not any(text in line for line in out):
        assert proc.poll() is None and time.monotonic() < deadline, out
        time.sleep(0.05)


def served_in_another_process(
    base: Path, interface: str, channel: str, hang: float, rate: int = 2
) -> None:
    """The two nodes of rigs/amp-canopen.yaml served in another process (``python -m
    rigdaq.sim.canopen_node``) on ``interface``/``channel`` at ``rate`` [Hz], rigdaq producing
    the SYNC: their mapping read by SDO, NMT start, 12 samples decoded to the values
    :func:`pattern` of each sample number, NMT stop. ``hang`` [s] bounds the waits (the imports
    of a process in the VM). The node process answers a SYNC in about 1 ms on the host, 60-80 ms
    in the VM, two nodes in one process: 2 Hz leaves each TPDO time to arrive before the next
    SYNC there."""
    rig = write_rig(
        base,
        **{
            "sample_rate: 500 Hz": f"sample_rate: {rate} Hz",
            "heartbeat_timeout: 1 s}\n": "heartbeat_timeout: 5 s}\n",  # a slow VM's CPU
            "framing:                          # each": "produce_sync: SYNC\n      framing:  #",
        },
    )
    cfg = on_channel(rig.can, interface, channel)
    node = ["-m", "rigdaq._startup", "rigdaq.sim.canopen_node"]  # without can's MF4 logger
    argv = [sys.executable, *node, str(base / "rig.yaml")]
    argv += ["--interface", interface, "--channel", channel, "--seconds", str(hang)]
    proc = processes.start(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out: list[str] = []
    reader = threading.Thread(target=_lines, args=(proc, out), daemon=True)
    reader.start()
    try:
        _wait_for(out, "serving AMP1, AMP2", proc, hang)
        with Acquisition(cfg, horizon=4) as acq:
            time.sleep(14.0 / rate)
            got = acq.poll(flush=True).samples
            h = acq.health.snapshot()
        time.sleep(1.0)  # the NMT stop reaches the nodes
    finally:
        try:
            processes.reap(proc, grace=60)
            reader.join(10)
        finally:
            processes.end(proc)
    assert h["canopen"]["AMP2"]["tpdos"][0] == "TPDO1 0x182 type 1 [0x9130sub1:32, 0x9130sub2:32]"
    assert h["canopen"]["AMP1"]["fault"] is None and h["canopen"]["AMP2"]["fault"] is None
    s = got.sample
    assert s.size >= 12 and np.array_equal(s, np.arange(s[0], s[0] + s.size)), s
    for cell, (node_id, sub) in {"L1": (1, 1), "L6": (1, 6), "L7": (2, 1), "L13": (2, 6)}.items():
        expected = np.array([pattern(node_id, sub, int(n)) for n in s]) * 1e-6
        assert np.allclose(got.values[cell], expected, rtol=0, atol=1e-9), cell
    for node in ("AMP1", "AMP2"):
        assert any(line.startswith(f"{node} PRE-OPERATIONAL after") for line in out), out
