"""Receive cost on SocketCAN: frames per second per core, python-can ``recv`` against rigdaq.

    scripts/vcan-run .venv/bin/python bench/bench_socketcan_recv.py [--frames 4900]

Needs a SocketCAN ``vcan0`` (on a host without AF_CAN, run it in the VM of scripts/vcan-run).
The frame stream is the default rig's (rigs/rigdaq.dbc: 6 bridge amplifiers and the actuator,
7 classic frames a sample), written once as a candump log and sent by can-utils' ``canplayer``
(a C process, so the sender's CPU is not the bench's). For each receive path the receiving
socket is opened first, then the frames are sent, then the path takes every frame. The cost
is CPU time per frame (``time.process_time`` of this process, or the receive thread's own CPU
clock), the measure that holds in an emulated VM where wall time does not. Paths, all on the
same frames in one run:

1. ``python-can recv``: a plain ``bus.recv()`` loop (one ``can.Message`` a frame), nothing else.
2. ``raw reader, recvmsg`` / ``raw reader, recvmmsg``: rigdaq's batch raw-socket reader
   (bus/rawcan.py) into Framess, one ``recvmsg_into`` a frame or one ``recvmmsg`` a batch.
3. ``acquisition, python-can``: rigdaq's Acquisition with ``raw_socketcan=False`` (receive
   thread on ``bus.recv``, a ring of Messages packed into a Frames at the poll).
4. ``acquisition, raw``: the same Acquisition with the raw reader (the default on socketcan).

Printed per path: the receive loop's frames/s per core (for the acquisitions: the receive
thread's CPU) and the whole path's (this process, with the acquisitions' one poll that packs,
decodes and aligns every frame), and the ratios against python-can's ``recv`` loop; exit
status 1 if a path lost frames.
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent / "tests"))

from bus.conftest import rig_config, sample_frames  # noqa: E402
from rigdaq.bus.acquire import Acquisition  # noqa: E402
from rigdaq.bus.open import DEFAULT_RCVBUF, kernel_drops, open_bus, tune_socket  # noqa: E402
from rigdaq.bus.rawcan import RawCanReader  # noqa: E402
from rigdaq.canmodel.encoder import BlockEncoder  # noqa: E402
from rigdaq.config.can import CanConfig  # noqa: E402


def write_log(path: Path, channel: str, samples: int) -> int:
    """The rig's frames for ``samples`` samples as a candump log; returns the frame count."""
    enc = BlockEncoder(ROOT.parent / "rigs" / "rigdaq.dbc")
    frames = sample_frames(enc, np.arange(samples))
    ids = {m: enc.decoder.message(m).frame_id for m in frames}
    lines = [
        f"(0.000000) {channel} {ids[m]:03X}#{frames[m][0][k].tobytes().hex().upper()}"
        for k in range(samples)
        for m in frames
    ]
    path.write_text("\n".join(lines) + "\n")
    return len(lines)


class Stream:
    """Sends the logged frames on the channel with canplayer, as fast as it goes."""

    def __init__(self, log: Path, frames: int) -> None:
        player = shutil.which("canplayer")
        if player is None:
            raise SystemExit("canplayer not found (Debian package can-utils)")
        self.cmd = [player, "-t", "-g", "0", "-I", str(log)]
        self.frames = frames

    def send(self) -> None:
        subprocess.run(self.cmd, check=True)


class Result(NamedTuple):
    """CPU seconds of the receive loop and of the whole path, frames received, kernel drops."""

    receive_cpu: float
    cpu: float
    frames: int
    drops: int


Path_ = Callable[[CanConfig, "Stream"], Result]


def _drain_python_can(cfg: CanConfig, stream: Stream) -> Result:
    bus = open_bus(cfg.buses[0])
    try:
        tune_socket(bus, DEFAULT_RCVBUF)
        stream.send()
        t0 = time.process_time()
        got = 0
        while got < stream.frames and bus.recv(1.0) is not None:
            got += 1
        cpu = time.process_time() - t0
        return Result(cpu, cpu, got, kernel_drops(bus) or 0)
    finally:
        bus.shutdown()


def _raw(method: str) -> Path_:
    def run(cfg: CanConfig, stream: Stream) -> Result:
        with RawCanReader.open(cfg.buses[0].channel, method=method) as reader:
            tune_socket(reader, DEFAULT_RCVBUF)
            stream.send()
            t0 = time.process_time()
            got = 0
            while got < stream.frames:
                block = reader.recv_block(1.0)
                if block is None:
                    break
                got += len(block)
            cpu = time.process_time() - t0
            return Result(cpu, cpu, got, max(kernel_drops(reader) or 0, reader.drops))

    return run


def _thread_cpu(thread: threading.Thread) -> float:
    assert thread.ident is not None
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


def _acquisition(raw: bool) -> Path_:
    def run(cfg: CanConfig, stream: Stream) -> Result:
        with Acquisition(cfg, raw_socketcan=raw) as acq:
            rx = acq.threads["rig"]
            t0, rx0 = time.process_time(), _thread_cpu(rx)
            stream.send()
            bus = acq.health.bus("rig")
            end = time.monotonic() + 600
            while bus.frames < stream.frames and time.monotonic() < end:
                time.sleep(0.02)
            rx_cpu = _thread_cpu(rx) - rx0
            samples = len(acq.poll().samples) + len(acq.poll(flush=True).samples)
            cpu = time.process_time() - t0
        h = acq.health
        whole = samples == stream.frames // 7 and h.samples_incomplete == 0
        got = bus.frames - h.frames_lost if whole else 0
        return Result(rx_cpu, cpu, got, bus.kernel_drops or 0)

    return run


PATHS: dict[str, Path_] = {
    "python-can recv": _drain_python_can,
    "raw reader, recvmsg": _raw("recvmsg"),
    "raw reader, recvmmsg": _raw("recvmmsg"),
    "acquisition, python-can": _acquisition(False),
    "acquisition, raw": _acquisition(True),
}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--channel", default="vcan0")
    p.add_argument("--frames", type=int, default=4900, help="frames per path (7 a sample)")
    a = p.parse_args(argv)
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind((a.channel,))
    except (OSError, AttributeError) as exc:
        print(
            f"bench_socketcan_recv: no SocketCAN {a.channel}: {exc}; run it inside "
            "scripts/vcan-run",
            file=sys.stderr,
        )
        return 2
    cfg = rig_config(a.channel, interface="socketcan")
    rates: dict[str, float] = {}
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "frames.log"
        stream = Stream(log, write_log(log, a.channel, max(1, a.frames // 7)))
        print(f"{stream.frames} frames per path on {a.channel} (sent by canplayer)")
        print(f"{'path':24s} {'receive loop':>28s}   {'whole path (+ decode)':>28s}")
        for name, path in PATHS.items():
            r = path(cfg, stream)
            rates[name] = r.frames / r.receive_cpu if r.receive_cpu > 0 else float("nan")
            lost = stream.frames - r.frames
            ok &= lost == 0
            n = max(r.frames, 1)
            print(
                f"{name:24s} {rates[name]:9,.0f} frames/s/core {r.receive_cpu / n * 1e6:7.1f} us"
                f"   {r.frames / r.cpu:9,.0f} frames/s/core {r.cpu / n * 1e6:7.1f} us"
                f"   (kernel drops {r.drops}{'' if lost == 0 else f', LOST {lost}'})"
            )
    pc = rates["python-can recv"]
    for name in list(PATHS)[1:]:
        print(f"ratio {name} / python-can recv (receive loop): {rates[name] / pc:6.2f}")
    acq = rates["acquisition, raw"] / rates["acquisition, python-can"]
    print(f"ratio acquisition raw / acquisition python-can (receive thread): {acq:6.2f}")
    print("result:", "no loss" if ok else "LOSS")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
