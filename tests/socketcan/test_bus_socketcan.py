"""Acquisition and the setpoint sender over a real SocketCAN vcan0, and interop with can-utils.

Run where vcan0 is up (``scripts/vcan-run`` boots a VM for hosts without AF_CAN). The VM
emulates the CPU, so these tests use small data and make no timing assertions.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import can
import numpy as np
import pytest

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.open import kernel_drops, open_bus, receive_nothing, tune_socket
from rigdaq.bus.sender import SetpointProcess
from rigdaq.bus.setpoint import Mode
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.can import CanConfig

from ..bus.conftest import DBC, FD_DBC, fd_config, fd_frames, interleave, rig_config, sample_frames

pytestmark = pytest.mark.socketcan


def _wait(pred: Callable[[], bool], timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise TimeoutError("condition not reached")
        time.sleep(0.01)


@pytest.fixture
def config(vcan_channel: str) -> CanConfig:
    return rig_config(vcan_channel, interface="socketcan")


@pytest.fixture(scope="module")
def encoder() -> BlockEncoder:
    return BlockEncoder(DBC)


@pytest.fixture
def tx(vcan_channel: str) -> Iterator[can.BusABC]:
    bus = can.Bus(interface="socketcan", channel=vcan_channel, ignore_config=True)
    yield bus
    bus.shutdown()


def _samples(acq: Acquisition, frames: int) -> SampleBlock:
    _wait(lambda: acq.health.bus("rig").frames >= frames)
    blocks = [acq.poll().samples, acq.poll(flush=True).samples]
    return SampleBlock.concatenate(blocks, acq.columns)


def test_acquisition_over_socketcan(config, tx, encoder) -> None:
    frames = sample_frames(encoder, np.arange(4080, 4130))
    with Acquisition(config) as acq:
        for m in interleave(frames, encoder):
            tx.send(m, timeout=1.0)
        s = _samples(acq, 7 * 50)
    assert len(s) == 50 and s.complete.all()
    assert s.counter.tolist() == [c % 4096 for c in range(4080, 4130)]
    np.testing.assert_allclose(s["L13"], frames["BRIDGE_R3"][1]["ch_b"], rtol=1e-12)
    bus = acq.health.bus("rig")
    assert bus.rcvbuf_bytes is not None and bus.rcvbuf_bytes >= 1 << 20  # raised from ~208 KiB
    assert bus.kernel_drops == 0
    assert acq.health.frames_lost == 0


def test_cansend_frames_decoded(config, encoder, can_utils, vcan_channel) -> None:
    data = encoder.encode("BRIDGE_F1", {"ch_a": 0.00123, "ch_b": -0.00234, "counter": 7})
    with Acquisition(config) as acq:
        for frame in (f"101#{data[0].tobytes().hex()}", "7AB#11", "101#0102"):
            subprocess.run([can_utils["cansend"], vcan_channel, frame], check=True)
        s = _samples(acq, 3)
    assert len(s) == 1 and not s.complete[0]
    assert s.counter.tolist() == [7]
    assert s["L1"][0] == pytest.approx(0.00123) and s["L2"][0] == pytest.approx(-0.00234)
    assert np.isnan(s["L3"][0])
    h = acq.health
    assert h.messages == {"BRIDGE_F1": 1}
    assert h.unknown_ids == {0x7AB: 1} and h.wrong_dlc == {"BRIDGE_F1": 1}


def test_error_frames_and_bus_off_over_socketcan(config, tx, encoder) -> None:
    msgs = list(interleave(sample_frames(encoder, np.arange(20)), encoder))
    crtl = can.Message(
        is_error_frame=True, arbitration_id=0x004, data=bytes([0, 1, 0, 0, 0, 0, 0, 0])
    )
    busoff = can.Message(is_error_frame=True, arbitration_id=0x040, data=bytes(8))
    with Acquisition(config, reopen_delay=0.05) as acq:
        for m in msgs[:70]:
            tx.send(m, timeout=1.0)
        tx.send(crtl, timeout=1.0)
        _wait(lambda: acq.health.bus("rig").frames >= 71)
        tx.send(busoff, timeout=1.0)
        _wait(lambda: acq.health.bus("rig").reopen_count == 1)
        for m in msgs[70:]:
            tx.send(m, timeout=1.0)
        s = _samples(acq, 142)
        assert acq.running
    b = acq.health.bus("rig")
    assert b.error_classes == {"controller": 1, "bus_off": 1}
    assert b.controller_status == {"rx_overflow": 1}
    assert b.bus_off_events == 1 and b.reopen_count == 1 and b.stopped is None
    assert len(s) == 20 and s.complete.all()


def test_setpoints_seen_in_candump(config, can_utils, vcan_channel, encoder) -> None:
    dump = subprocess.Popen(
        [can_utils["candump"], "-L", f"{vcan_channel},050:7FF"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(0.5)
        values = [i * 1e-4 for i in range(1, 21)]
        s = SetpointProcess(config.bus(config.setpoint.bus), rate=100.0, capacity=64)
        try:
            s.start()
            for v in values:
                assert s.put(v, Mode.RUN)
            _wait(lambda: s.pending == 0 and s.frames_sent >= 25)
        finally:
            s.stop()
        time.sleep(0.3)
    finally:
        dump.terminate()
        out, _ = dump.communicate(timeout=10)
    rows = [line.split()[2].split("#") for line in out.splitlines() if line.strip()]
    assert rows and all(r[0] == "050" for r in rows)
    data = np.array([list(bytes.fromhex(r[1])) for r in rows], np.uint8)
    got = encoder.decoder.decode_message("SETPOINT", data)
    assert len(rows) == s.frames_sent
    assert (np.diff(got["heartbeat"]) % 256 == 1).all()
    steps = np.diff(got["counter"])
    assert set(steps.tolist()) <= {0, 1} and got["counter"][-1] == 20
    new = np.flatnonzero(np.diff(np.concatenate([[0], got["counter"]])) == 1)
    np.testing.assert_allclose(got["disp_cmd"][new], values, atol=5e-7)


def test_receive_buffer_and_kernel_drops(config, tx, encoder) -> None:
    """The ~320-frame default buffer trap: a raised buffer keeps a 5,000-frame burst whole, and a
    small one shows its losses in the SO_MEMINFO drop count instead of hiding them."""
    frame = can.Message(arbitration_id=0x101, data=bytes(8), is_extended_id=False)
    for size, n in ((8 << 20, 5000), (4096, 2000)):
        rx = open_bus(config.buses[0])
        try:
            tune_socket(rx, size)
            assert kernel_drops(rx) == 0
            for _ in range(n):
                tx.send(frame, timeout=1.0)
            got = 0
            while rx.recv(0.2) is not None:
                got += 1
            drops = kernel_drops(rx)
        finally:
            rx.shutdown()
        assert drops is not None and got + drops == n
        assert (drops == 0) if size > 4096 else (drops > 0)


def test_can_fd_acquisition_and_cansend_interop(can_utils, vcan_channel) -> None:
    """A rig file with ``fd: true`` on vcan0 (MTU 72): 64-byte FD frames from python-can and from
    can-utils' ``cansend ID##F<data>`` decode next to classic frames, nothing lost."""
    mtu = int(Path(f"/sys/class/net/{vcan_channel}/mtu").read_text())
    assert mtu == 72, f"{vcan_channel} has MTU {mtu}; CAN FD needs 72 (ip link set vcan0 mtu 72)"
    encoder = BlockEncoder(FD_DBC)
    frames = fd_frames(encoder, np.arange(4080, 4111))
    msgs = list(interleave(frames, encoder))
    last = msgs[-2:]  # sample 4110: its FD frame goes through cansend, its classic one python-can
    with (
        can.Bus(interface="socketcan", channel=vcan_channel, fd=True, ignore_config=True) as tx,
        Acquisition(fd_config(vcan_channel, interface="socketcan")) as acq,
    ):
        for m in msgs[:-2]:
            tx.send(m, timeout=1.0)
        fd_line = f"{last[0].arbitration_id:03X}##0{bytes(last[0].data).hex()}"
        subprocess.run([can_utils["cansend"], vcan_channel, fd_line], check=True)
        tx.send(last[1], timeout=1.0)
        s = _samples(acq, len(msgs))
    assert len(s) == 31 and s.complete.all()
    assert s.counter.tolist() == [c % 4096 for c in range(4080, 4111)]
    np.testing.assert_allclose(s["L13"], frames["BRIDGE_FD"][1]["ch_12"], rtol=1e-12)
    np.testing.assert_allclose(s["L1"], frames["BRIDGE_FD"][1]["ch_01"], rtol=1e-12)
    np.testing.assert_allclose(s["actuator_force"], frames["ACTUATOR_FB"][1]["force"])
    assert acq.health.messages == {"BRIDGE_FD": 31, "ACTUATOR_FB": 31}
    assert acq.health.wrong_dlc == {} and acq.health.frames_lost == 0


def test_send_only_socket_receives_nothing(vcan_channel, tx) -> None:
    """An empty CAN_RAW_FILTER: the kernel queues nothing for the setpoint sender's socket, so
    its buffer never fills; the sender needs no draining there."""
    with (
        can.Bus(interface="socketcan", channel=vcan_channel, ignore_config=True) as quiet,
        can.Bus(interface="socketcan", channel=vcan_channel, ignore_config=True) as listener,
    ):
        assert receive_nothing(quiet)
        frame = can.Message(arbitration_id=0x123, data=bytes(8), is_extended_id=False)
        for _ in range(50):
            tx.send(frame, timeout=1.0)
        got = [listener.recv(5.0) for _ in range(50)]
        assert all(m is not None and m.arbitration_id == 0x123 for m in got)
        assert quiet.recv(0.2) is None
        quiet.send(frame, timeout=1.0)  # it still sends
        echo = listener.recv(5.0)
        assert echo is not None and echo.arbitration_id == 0x123
