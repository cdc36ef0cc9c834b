"""The batch raw-socket reader against python-can's own SocketCAN parsing, on the host.

The host has no AF_CAN, but the reader only needs a datagram socket that delivers
``struct can_frame``/``canfd_frame`` records with ``SO_TIMESTAMPNS``: an AF_UNIX datagram pair
does. The same frame bytes (built by python-can's ``build_can_frame``, or raw headers) go to
python-can's ``capture_message`` through one pair and to :class:`RawCanReader` through another;
the block must equal ``Frames.from_messages`` of python-can's Messages field by field.
On vcan0 the same comparison runs frame by frame, with the same kernel timestamps
(tests/socketcan/test_rawcan_socketcan.py).
"""

from __future__ import annotations

import socket
import struct
import time
from collections.abc import Iterator

import can
import numpy as np
import pytest
from can.interfaces.socketcan.socketcan import build_can_frame, capture_message
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.open import open_bus
from rigdaq.bus.rawcan import CAN_MTU, CANFD_MTU, RawCanReader, parse_frames
from rigdaq.bus.ring import BlockRing
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames

from .conftest import CELLS, DBC

_FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
_HEADER = struct.Struct("=IBB1xB")


def _pair() -> tuple[socket.socket, socket.socket]:
    tx, rx = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, 35, 1)  # SO_TIMESTAMPNS
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    tx.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    return tx, rx


METHODS = ("recvmmsg", "recvmsg")


@pytest.fixture(params=METHODS)
def reader_pair(request: pytest.FixtureRequest) -> Iterator[tuple[socket.socket, RawCanReader]]:
    tx, rx = _pair()
    reader = RawCanReader(rx, width=64, batch=64, method=request.param)
    yield tx, reader
    tx.close()
    reader.shutdown()


def _python_can(frames: list[bytes]) -> list[can.Message]:
    tx, rx = _pair()
    try:
        for f in frames:
            tx.send(f)
        msgs = [capture_message(rx) for _ in frames]
    finally:
        tx.close()
        rx.close()
    return [m for m in msgs if m is not None]


def _raw(frames: list[bytes], width: int, method: str, batch: int = 64) -> Frames:
    tx, rx = _pair()
    blocks = []
    with RawCanReader(rx, width=width, batch=batch, method=method) as reader:
        try:
            for f in frames:
                tx.send(f)
            while sum(len(b) for b in blocks) < len(frames):
                block = reader.recv_block(1.0)
                assert block is not None
                blocks.append(block)
            assert reader.recv_block(0.0) is None
        finally:
            tx.close()
    return Frames.concatenate(blocks)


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


def _assert_same(got: Frames, want: Frames) -> None:
    assert len(got) == len(want)
    for f in _FIELDS:
        np.testing.assert_array_equal(getattr(got, f), getattr(want, f), err_msg=f)
        assert getattr(got, f).dtype == getattr(want, f).dtype, f


@st.composite
def messages(draw: st.DrawFn) -> can.Message:
    fd = draw(st.booleans())
    ext = draw(st.booleans())
    kind = draw(st.sampled_from(["data", "data", "remote", "error"]))
    ident = draw(st.integers(0, 0x1FFFFFFF if ext else 0x7FF))
    n = draw(st.sampled_from(_FD_LENGTHS if fd else _FD_LENGTHS[:9]))
    data = draw(st.binary(min_size=n, max_size=n))
    return can.Message(
        arbitration_id=ident,
        is_extended_id=ext,
        is_remote_frame=kind == "remote" and not fd,
        is_error_frame=kind == "error",
        is_fd=fd,
        bitrate_switch=fd and draw(st.booleans()),
        error_state_indicator=fd and draw(st.booleans()),
        dlc=draw(st.integers(0, 8)) if kind == "remote" and not fd else None,
        data=data,
    )


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=60, deadline=None)
@given(st.lists(messages(), min_size=1, max_size=40), st.sampled_from([8, 64]))
def test_frames_equal_python_can(method: str, msgs: list[can.Message], width: int) -> None:
    frames = [build_can_frame(m) for m in msgs]
    want = Frames.from_messages(_python_can(frames), width)
    _assert_same(_raw(frames, width, method, batch=16), want)


@st.composite
def raw_frames(draw: st.DrawFn) -> bytes:
    """Headers python-can must also read: any id and flag bits, odd length bytes, len8_dlc,
    flags on classic frames, bytes after the data."""
    fd = draw(st.booleans())
    size = CANFD_MTU if fd else CAN_MTU
    length = draw(st.integers(0, 64))
    head = _HEADER.pack(
        draw(st.integers(0, 0xFFFFFFFF)),
        length,
        draw(st.integers(0, 255)),
        draw(st.integers(0, 255)),
    )
    return head + draw(st.binary(min_size=size - 8, max_size=size - 8))


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=60, deadline=None)
@given(st.lists(raw_frames(), min_size=1, max_size=30), st.sampled_from([8, 64]))
def test_raw_headers_equal_python_can(method: str, frames: list[bytes], width: int) -> None:
    want = Frames.from_messages(_python_can(frames), width)
    _assert_same(_raw(frames, width, method), want)


@given(st.integers(0, 2**33), st.integers(0, 999_999_999))  # int64 ns: up to the year 2242
def test_timestamp_as_python_can_computes_it(sec: int, nsec: int) -> None:
    slots = np.zeros((1, CANFD_MTU), np.uint8)
    block = parse_frames(slots, np.array([CAN_MTU]), np.array([[sec, nsec]], np.int64))
    assert block.t_ns[0] == sec * 1_000_000_000 + nsec  # the kernel's ns, exact
    # python-can's float seconds (capture_message: sec + nsec * 1e-9), to their own precision
    assert block.timestamp[0] == pytest.approx(sec + nsec * 1e-9, rel=1e-15, abs=1e-9)


def test_kernel_timestamps_from_the_socket(reader_pair) -> None:
    tx, reader = reader_pair
    before = time.time()
    tx.send(build_can_frame(can.Message(arbitration_id=0x101, data=bytes(8))))
    block = reader.recv_block(1.0)
    assert block is not None and len(block) == 1
    assert before - 1.0 < block.timestamp[0] < before + 5.0


def test_batches_and_empty_socket(reader_pair) -> None:
    tx, reader = reader_pair
    assert reader.recv_block(0.01) is None
    frames = [
        build_can_frame(can.Message(arbitration_id=i, is_extended_id=False, data=[i % 256]))
        for i in range(150)
    ]
    for f in frames:
        tx.send(f)
    sizes = []
    ids = []
    while (block := reader.recv_block(0.05)) is not None:
        sizes.append(len(block))
        ids += block.id.tolist()
    assert sizes == [64, 64, 22] and ids == list(range(150))
    assert reader.drops == 0


class _FailingSocket(socket.socket):
    """A real datagram socket whose third read fails (an interface going down mid-batch)."""

    calls = 0

    def recvmsg_into(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        self.calls += 1
        if self.calls == 3:
            raise OSError(100, "Network is down")
        return super().recvmsg_into(*args, **kwargs)


def test_error_after_frames_comes_after_them() -> None:
    """Frames read before a socket error are returned first; the error comes on the next call."""
    tx, rx0 = _pair()
    rx = _FailingSocket(socket.AF_UNIX, socket.SOCK_DGRAM, fileno=rx0.detach())
    reader = RawCanReader(rx, batch=8, method="recvmsg")
    for i in range(4):
        tx.send(build_can_frame(can.Message(arbitration_id=i, data=bytes(8))))
    block = reader.recv_block(1.0)
    assert block is not None and block.id.tolist() == [0, 1]
    with pytest.raises(OSError, match="Network is down"):
        reader.recv_block(0.0)
    block = reader.recv_block(0.0)
    assert block is not None and block.id.tolist() == [2, 3]
    reader.shutdown()
    with pytest.raises(ValueError, match="batch"):
        RawCanReader(tx, batch=0)
    with pytest.raises(ValueError, match="method"):
        RawCanReader(tx, method="recv")
    tx.close()


@pytest.mark.parametrize("method", METHODS)
def test_socket_errors_raised(method: str) -> None:
    """A closed socket is an OSError from either method; a socket that gives no kernel
    timestamps is refused (a frame without its receive time is never passed on)."""
    tx, rx = _pair()
    reader = RawCanReader(rx, method=method)
    reader.shutdown()
    with pytest.raises(OSError):
        reader.recv_block(0.0)
    plain_tx, plain_rx = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with RawCanReader(plain_rx, method=method) as reader:
        plain_tx.send(build_can_frame(can.Message(arbitration_id=1)))
        with pytest.raises(ValueError, match="timestamp"):
            reader.recv_block(1.0)
    for s in (tx, plain_tx):
        s.close()


def _block(ids: list[int]) -> Frames:
    return Frames.from_messages([can.Message(arbitration_id=i, data=[i]) for i in ids])


def test_block_ring_keeps_order_and_counts_loss() -> None:
    r = BlockRing(10)
    assert r.put(_block(list(range(6)))) == 6
    assert r.put(_block(list(range(6, 12)))) == 4  # 10 and 11 refused
    assert len(r) == 10 and r.lost == 2 and r.high_water == 10
    first = r.block(3, 8)
    assert first.id.tolist() == [0, 1, 2] and len(r) == 7
    assert r.put(_block([20, 21])) == 2
    rest = r.block(None, 8)
    assert rest.id.tolist() == [3, 4, 5, 6, 7, 8, 9, 20, 21]
    assert rest.data[:, 0].tolist() == [3, 4, 5, 6, 7, 8, 9, 20, 21]
    assert len(r) == 0 and len(r.block(None, 64)) == 0 and r.block(5, 64).data.shape == (0, 64)
    with pytest.raises(ValueError):
        BlockRing(0)


class _SocketPairs:
    """``RawCanReader.open`` for a socketcan bus, on AF_UNIX pairs: the acquisition's raw path
    (ring, error frames, bus-off reopen, ring loss) runs unchanged; ``tx`` sends into the reader
    opened last."""

    def __init__(self) -> None:
        self.opened: list[tuple[socket.socket, RawCanReader]] = []

    def open(self, channel: str, *, fd: bool = False, batch: int = 512) -> RawCanReader:
        tx, rx = _pair()
        reader = RawCanReader(rx, width=64 if fd else 8, batch=batch)
        self.opened.append((tx, reader))
        return reader

    def send(self, msgs: list[can.Message]) -> None:
        tx = self.opened[-1][0]
        for m in msgs:
            tx.send(build_can_frame(m))

    def close(self) -> None:
        for tx, _ in self.opened:
            tx.close()


@pytest.fixture
def pairs(monkeypatch: pytest.MonkeyPatch) -> Iterator[_SocketPairs]:
    p = _SocketPairs()
    monkeypatch.setattr(RawCanReader, "open", p.open)
    yield p
    p.close()


def _wait(pred, timeout: float = 10.0) -> None:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < end, "condition not reached"
        time.sleep(0.005)


def test_acquisition_raw_path(pairs: _SocketPairs) -> None:
    """A socketcan bus is received by the raw reader into a BlockRing: samples decode as on
    python-can's path; an error frame is counted; bus-off reopens the socket and goes on."""
    from .conftest import interleave, rig_config, sample_frames

    encoder = BlockEncoder(DBC)
    frames = sample_frames(encoder, np.arange(40))
    msgs = list(interleave(frames, encoder))
    crtl = can.Message(
        is_error_frame=True, arbitration_id=0x004, data=bytes([0, 1, 0, 0, 0, 0, 0, 0])
    )
    busoff = can.Message(is_error_frame=True, arbitration_id=0x040, data=bytes(8))
    with Acquisition(rig_config("vcan-test", interface="socketcan"), reopen_delay=0.01) as acq:
        assert isinstance(acq.rings["rig"], BlockRing)
        h = acq.health.bus("rig")
        pairs.send([*msgs[:140], crtl])
        _wait(lambda: h.frames == 141)
        blocks = [acq.poll().samples]
        pairs.send([busoff])
        _wait(lambda: h.reopen_count == 1 and len(pairs.opened) == 2)
        pairs.send(msgs[140:])
        _wait(lambda: h.frames == len(msgs) + 2)
        blocks += [acq.poll().samples, acq.poll(flush=True).samples]
        assert acq.running
    s = SampleBlock.concatenate(blocks, acq.columns)
    assert len(s) == 40 and s.complete.all() and s.counter.tolist() == list(range(40))
    np.testing.assert_allclose(s["L13"], frames["BRIDGE_R3"][1]["ch_b"], rtol=1e-12)
    assert h.error_classes == {"controller": 1, "bus_off": 1} and h.bus_off_events == 1
    assert h.controller_status == {"rx_overflow": 1} and h.stopped is None
    assert h.kernel_drops == 0 and acq.health.frames_lost == 0


def test_acquisition_raw_ring_loss_counted_per_id(pairs: _SocketPairs) -> None:
    from .conftest import interleave, rig_config, sample_frames

    encoder = BlockEncoder(DBC)
    msgs = list(interleave(sample_frames(encoder, np.arange(30)), encoder))
    acq = Acquisition(rig_config("vcan-test", interface="socketcan"), ring_capacity=70)
    with acq:
        pairs.send(msgs)
        _wait(lambda: acq.health.bus("rig").frames == 210)
    b = acq.health.bus("rig")
    ids = [encoder.decoder.message(m).frame_id for m in (*CELLS, "ACTUATOR_FB")]
    assert b.buffer_full == 140 and acq.rings["rig"].lost == 140
    assert b.ring_dropped == {(fid, False): 20 for fid in ids}
    assert acq.rings["rig"].high_water == 70


def test_python_can_kept_for_other_interfaces_and_on_request() -> None:
    from .conftest import rig_config

    assert not isinstance(Acquisition(rig_config("x")).rings["rig"], BlockRing)
    cfg = rig_config("x", interface="socketcan")
    assert not isinstance(Acquisition(cfg, raw_socketcan=False).rings["rig"], BlockRing)
    own = Acquisition(cfg, opener=lambda c: open_bus(c, receive_own_messages=True))
    assert not isinstance(own.rings["rig"], BlockRing)  # a caller's opener is used as given
