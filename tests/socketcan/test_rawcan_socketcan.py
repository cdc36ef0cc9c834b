"""The batch raw-socket reader on a real vcan0: frame by frame equal to python-can, drops counted.

A python-can bus and a :class:`RawCanReader` listen on vcan0 at once; a third socket sends
frames of every kind. Both sockets get clones of the same kernel buffer, so even the kernel
timestamps must agree (to python-can's float precision). The acquisition's own use of the
reader runs in test_bus_socketcan.py (every Acquisition on ``socketcan`` now receives through it).
"""

from __future__ import annotations

import subprocess
import time

import can
import numpy as np
import pytest

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.open import kernel_drops, tune_socket
from rigdaq.bus.rawcan import RawCanReader
from rigdaq.bus.ring import BlockRing
from rigdaq.canmodel.frames import Frames

from ..bus.conftest import rig_config

pytestmark = pytest.mark.socketcan

_FIELDS = (
    "id",
    "dlc",
    "data",
    "is_error",
    "is_extended",
    "is_remote",
    "is_fd",
    "brs",
    "esi",
)


def _every_kind() -> list[can.Message]:
    out = [
        can.Message(arbitration_id=0x101, is_extended_id=False, data=bytes(range(8))),
        can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b""),
        can.Message(arbitration_id=0x1ABCDE12, is_extended_id=True, data=b"\x01\x02\x03"),
        can.Message(arbitration_id=0x123, is_extended_id=False, is_remote_frame=True, dlc=5),
        can.Message(arbitration_id=0x1FFFFFFF, is_extended_id=True, is_remote_frame=True, dlc=8),
        can.Message(
            is_error_frame=True, arbitration_id=0x044, data=bytes([0, 1, 0, 0, 0, 0, 0, 0])
        ),
    ]
    for n, brs, esi in ((64, True, False), (12, False, True), (3, True, True), (48, False, False)):
        out.append(
            can.Message(
                arbitration_id=0x18FF0000 + n,
                is_extended_id=True,
                is_fd=True,
                bitrate_switch=brs,
                error_state_indicator=esi,
                data=bytes((7 * i + n) % 256 for i in range(n)),
            )
        )
    return out * 3


def test_reader_frames_equal_python_can(vcan_channel: str) -> None:
    msgs = _every_kind()
    with (
        can.Bus(interface="socketcan", channel=vcan_channel, fd=True, ignore_config=True) as tx,
        can.Bus(interface="socketcan", channel=vcan_channel, fd=True, ignore_config=True) as pc,
        RawCanReader.open(vcan_channel, fd=True, batch=7) as reader,
        RawCanReader.open(vcan_channel, fd=True, batch=7, method="recvmsg") as loop,
    ):
        for m in msgs:
            tx.send(m, timeout=1.0)
        want = [pc.recv(5.0) for _ in msgs]
        got = {r.method: _read_all(r, len(msgs)) for r in (reader, loop)}
    assert reader.method == "recvmmsg" and all(m is not None for m in want)
    expect = Frames.from_messages([m for m in want if m is not None], 64)
    for block in got.values():
        assert len(block) == len(msgs)
        for f in _FIELDS:
            np.testing.assert_array_equal(getattr(block, f), getattr(expect, f), err_msg=f)
        # the same kernel timestamps: exact ns here, python-can's float seconds there (~0.2 us)
        np.testing.assert_allclose(block.timestamp, expect.timestamp, rtol=0, atol=1e-6)
    assert expect.is_fd.sum() == 12 and expect.is_error.sum() == 3 and expect.is_remote.sum() == 6


def _read_all(reader: RawCanReader, n: int) -> Frames:
    blocks = []
    while sum(len(b) for b in blocks) < n:
        block = reader.recv_block(5.0)
        assert block is not None
        blocks.append(block)
    assert reader.recv_block(0.1) is None and reader.drops == 0
    assert len(blocks[0]) == reader.batch
    return Frames.concatenate(blocks)


def test_kernel_drops_from_rxq_ovfl_reach_link_health(vcan_channel: str, can_utils) -> None:
    """A small receive buffer and a C sender: the kernel drops frames; SO_RXQ_OVFL on the reader
    counts them exactly (received + dropped = sent), and the acquisition accounts for every frame
    with the kernel-drop cause of link health."""
    n = 2000
    with RawCanReader.open(vcan_channel) as reader:
        tune_socket(reader, 4096)
        cmd = [can_utils["cangen"], vcan_channel, "-g", "0", "-p", "10", "-n", str(n), "-I", "7A0"]
        subprocess.run(cmd, check=True)
        got = 0
        while (block := reader.recv_block(0.5)) is not None:
            got += len(block)
        subprocess.run([can_utils["cansend"], vcan_channel, "7A1#"], check=True)
        block = reader.recv_block(5.0)
        assert block is not None and block.id.tolist() == [0x7A1]
        assert reader.drops > 0 and got + reader.drops == n
        assert kernel_drops(reader) == reader.drops  # the same counter as SO_MEMINFO's

    cfg = rig_config(vcan_channel, interface="socketcan")
    with Acquisition(cfg, rcvbuf=4096) as acq:
        assert isinstance(acq.rings["rig"], BlockRing)
        subprocess.run(cmd, check=True)
        bus = acq.health.bus("rig")
        end = time.monotonic() + 60
        while bus.frames + (bus.kernel_drops or 0) < n:
            assert time.monotonic() < end, bus.as_dict()
            acq.poll()
            time.sleep(0.1)
    assert bus.frames + (bus.kernel_drops or 0) == n  # every frame received or counted
    assert acq.health.lost_by_cause["kernel_drop"] == bus.kernel_drops
