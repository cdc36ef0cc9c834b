"""python-can's ``socketcan`` interface on vcan0 against the kernel and can-utils.

Frames injected with ``cansend`` and ``cangen`` reach a python-can bus, frames python-can sends
appear in ``candump``, and error frames are delivered by default (the way rigdaq sees bus-off on
socketcan). These run inside the emulated VM of scripts/vcan-run, 50-75x slower than the host:
the time limits below are generous bounds against hanging, never timing assertions.
"""

from __future__ import annotations

import struct
import subprocess
import time
from pathlib import Path

import can
import pytest
from can.interfaces.socketcan import constants

LIMIT = 60.0  # s; upper bound for anything to happen in the VM, not a performance figure
CAN_ERR_FLAG = 0x20000000
CAN_ERR_MASK = 0x1FFFFFFF
CAN_ERR_BUSOFF = 0x40


def raw_receivers(channel: str) -> int:
    """Number of CAN_RAW receive-list entries bound to ``channel`` (from /proc/net/can).

    A program that has bound a CAN_RAW socket (candump, say) adds at least one entry, so once
    this number grows that program can no longer miss a frame.
    """
    total = 0
    for path in Path("/proc/net/can").glob("rcvlist_*"):
        for line in path.read_text().splitlines():
            fields = line.split()
            if len(fields) >= 2 and fields[0] == channel and fields[-1] == "raw":
                total += 1
    return total


def wait_for_receivers(channel: str, more_than: int, proc: subprocess.Popen[str]) -> None:
    """Wait until ``channel`` has more than ``more_than`` CAN_RAW receivers, or fail."""
    deadline = time.monotonic() + LIMIT
    while raw_receivers(channel) <= more_than:
        if proc.poll() is not None:
            pytest.fail(f"{proc.args} exited early with status {proc.returncode}")
        if time.monotonic() > deadline:
            pytest.fail(f"{proc.args} never bound a CAN_RAW socket on {channel}")
        time.sleep(0.05)


def candump_capture(
    candump_path: str,
    bus: can.BusABC,
    channel: str,
    sent: list[can.Message],
    *options: str,
    cwd: Path | None = None,
) -> str:
    """Send ``sent`` on ``bus`` while ``candump OPTIONS -n len(sent) channel`` listens; return what
    candump printed once it has exited after the last frame (or fail)."""
    before = raw_receivers(channel)
    args = [candump_path, *options, "-n", str(len(sent)), channel]
    with subprocess.Popen(
        args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    ) as candump:
        try:
            wait_for_receivers(channel, before, candump)
            for msg in sent:
                bus.send(msg, timeout=LIMIT)
            out, _ = candump.communicate(timeout=LIMIT)  # -n: it exits after the last frame
        finally:
            candump.kill()
    assert candump.returncode == 0, out
    return out


def recv_frames(bus: can.BusABC, count: int) -> list[can.Message]:
    """Receive ``count`` frames from ``bus``, failing if they do not all arrive."""
    frames: list[can.Message] = []
    deadline = time.monotonic() + LIMIT
    while len(frames) < count and time.monotonic() < deadline:
        msg = bus.recv(timeout=1.0)
        if msg is not None:
            frames.append(msg)
    if len(frames) < count:
        pytest.fail(f"received {len(frames)} of {count} frames")
    return frames


def run(*args: str) -> None:
    """Run a can-utils command to its end; fail with its output when it fails."""
    done = subprocess.run(args, capture_output=True, text=True, timeout=LIMIT, check=False)
    if done.returncode != 0:
        pytest.fail(f"{args} exited {done.returncode}: {done.stdout}{done.stderr}")


def test_cansend_frames_reach_python_can(vcan_bus, can_utils, vcan_channel):
    run(can_utils["cansend"], vcan_channel, "123#DEADBEEF")
    run(can_utils["cansend"], vcan_channel, "1ABCDEF0#0102")
    run(can_utils["cansend"], vcan_channel, "7FF#")
    std, ext, empty = recv_frames(vcan_bus, 3)
    assert (std.arbitration_id, std.is_extended_id, std.dlc) == (0x123, False, 4)
    assert bytes(std.data) == bytes.fromhex("DEADBEEF")
    assert (ext.arbitration_id, ext.is_extended_id, bytes(ext.data)) == (0x1ABCDEF0, True, b"\1\2")
    assert (empty.arbitration_id, empty.dlc, bytes(empty.data)) == (0x7FF, 0, b"")
    for msg in (std, ext, empty):
        assert msg.channel == vcan_channel
        assert not msg.is_error_frame and not msg.is_remote_frame
        # python-can derives is_rx from MSG_DONTROUTE, which the kernel sets on every frame a
        # local socket sent: on vcan, frames from other programs arrive with is_rx False too.
        assert not msg.is_rx
        assert msg.timestamp > 0


def test_python_can_frames_appear_in_candump(vcan_bus, can_utils, vcan_channel):
    sent = [
        can.Message(arbitration_id=0x123, data=bytes.fromhex("DEADBEEF"), is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDEF0, data=b"\x01\x02", is_extended_id=True),
        can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
    ]
    out = candump_capture(can_utils["candump"], vcan_bus, vcan_channel, sent, "-L")
    # -L lines: "(seconds.micros) vcan0 ID#DATA", 3 hex digits for 11-bit ids, 8 for 29-bit ones
    lines = [line.split(maxsplit=1)[1] for line in out.splitlines()]
    assert lines == [
        f"{vcan_channel} 123#DEADBEEF",
        f"{vcan_channel} 1ABCDEF0#0102",
        f"{vcan_channel} 7FF#",
    ]


def test_cangen_burst_is_received_in_order(vcan_bus, can_utils, vcan_channel):
    # 200 frames stay below the ~280-320 frames a default-sized receive buffer holds
    # (net.core.rmem_default; the VM raises it), so the burst may be sent before reading on
    # any host.
    count = 200
    run(
        can_utils["cangen"],
        vcan_channel,
        "-n",
        str(count),
        "-g",
        "0",
        "-I",
        "42A",
        "-L",
        "8",
        "-D",
        "i",
    )
    frames = recv_frames(vcan_bus, count)
    assert {(m.arbitration_id, m.dlc, m.is_extended_id) for m in frames} == {(0x42A, 8, False)}
    # -D i: the payload is a little-endian 64-bit counter that advances by one per frame
    counters = [struct.unpack("<Q", bytes(m.data))[0] for m in frames]
    assert counters == list(range(counters[0], counters[0] + count))
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps)
    assert vcan_bus.recv(timeout=0.5) is None


def test_error_frames_are_delivered_by_default(vcan_bus, can_utils, vcan_channel):
    err_filter = vcan_bus.socket.getsockopt(constants.SOL_CAN_RAW, constants.CAN_RAW_ERR_FILTER, 4)
    assert struct.unpack("=I", err_filter)[0] == CAN_ERR_MASK
    # an error frame carrying the bus-off class, as a CAN controller driver reports it
    run(can_utils["cansend"], vcan_channel, f"{CAN_ERR_FLAG | CAN_ERR_BUSOFF:08X}#0000000000000000")
    (msg,) = recv_frames(vcan_bus, 1)
    assert msg.is_error_frame
    assert msg.arbitration_id & CAN_ERR_BUSOFF


def test_error_frames_can_be_ignored(vcan_channel, can_utils):
    with can.Bus(interface="socketcan", channel=vcan_channel, ignore_rx_error_frames=True) as bus:
        run(can_utils["cansend"], vcan_channel, f"{CAN_ERR_FLAG | CAN_ERR_BUSOFF:08X}#00")
        run(can_utils["cansend"], vcan_channel, "321#01")
        (msg,) = recv_frames(bus, 1)
    assert (msg.arbitration_id, msg.is_error_frame) == (0x321, False)
