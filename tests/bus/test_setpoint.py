"""Setpoint stream: counter follows the producer, heartbeat follows the stream, errors visible."""

from __future__ import annotations

import threading
import time

import can
import numpy as np
import pytest

from rigdaq.bus.setpoint import MODE_HOLD, SetpointStream
from rigdaq.errors import BusError

from .conftest import rig_config


def _wait(pred, timeout: float = 5.0) -> None:
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise TimeoutError("condition not reached")
        time.sleep(0.002)


@pytest.fixture
def buses(channel):
    with (
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as tx,
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as rx,
    ):
        yield tx, rx


def _received(rx: can.BusABC, encoder) -> dict[str, np.ndarray]:
    msgs = []
    while (m := rx.recv(0)) is not None:
        msgs.append(m)
    assert all(m.arbitration_id == 0x050 for m in msgs)
    data = np.array([list(m.data) for m in msgs], np.uint8).reshape(-1, 8)
    return encoder.decoder.decode_message("SETPOINT", data)


def test_counter_and_heartbeat_follow_each_setpoint(buses, encoder) -> None:
    tx, rx = buses
    values = np.round(np.linspace(-0.01, 0.01, 40), 6)
    s = SetpointStream(tx, encoder, iter(values), rate=1000.0)
    with s:
        _wait(lambda: s.exhausted and s.frames_sent > 60)
    got = _received(rx, encoder)
    n = len(got["counter"])
    assert n == s.frames_sent
    assert (np.diff(got["heartbeat"]) % 256 == 1).all()  # every frame
    new = np.flatnonzero(np.diff(np.concatenate([[0], got["counter"]])) != 0)
    assert (np.diff(got["counter"]) >= 0).all() and got["counter"][-1] == 40
    np.testing.assert_allclose(got["disp_cmd"][new], values, atol=5e-7)
    assert s.new_setpoints == 40 and s.stale_frames == n - 40
    assert (got["mode"] == 1).all()


def test_counter_stops_when_producer_stalls_heartbeat_continues(buses, encoder) -> None:
    tx, rx = buses
    release = threading.Event()

    def producer():
        yield from (0.001, 0.002, 0.003)
        release.wait()  # stalls
        yield 0.004

    s = SetpointStream(tx, encoder, producer(), rate=1000.0).start()
    try:
        _wait(lambda: s.new_setpoints == 3)
        _received(rx, encoder)
        _wait(lambda: s.stale_frames > 30)
        stalled = _received(rx, encoder)
        assert (stalled["counter"] == 3).all() and len(stalled["counter"]) > 20
        assert len(np.unique(stalled["heartbeat"])) > 20
        assert stalled["disp_cmd"][-1] == pytest.approx(0.003)
        release.set()
        _wait(lambda: s.new_setpoints == 4)
        s.mode = MODE_HOLD
        n = s.frames_sent
        _wait(lambda: s.exhausted and s.frames_sent > n + 1)
    finally:
        s.stop()
    after = _received(rx, encoder)
    assert after["counter"][-1] == 4 and after["mode"][-1] == MODE_HOLD


def test_heartbeat_stops_with_the_stream(buses, encoder) -> None:
    tx, rx = buses
    s = SetpointStream(tx, encoder, iter(lambda: 0.0, 1), rate=1000.0).start()
    _wait(lambda: s.frames_sent > 10)
    s.stop()
    s.stop()
    assert not s.running
    _received(rx, encoder)
    sent = s.frames_sent
    time.sleep(0.05)
    assert rx.recv(0) is None and s.frames_sent == sent


def test_send_error_is_recorded_and_stops_the_stream(buses, encoder) -> None:
    tx, _ = buses
    s = SetpointStream(tx, encoder, iter(lambda: 0.0, 1), rate=2000.0, max_consecutive_errors=5)
    tx.shutdown()  # every send now raises CanOperationError
    s.start()
    _wait(lambda: not s.running)
    assert s.send_errors == 5 and "closed" in (s.last_error or "")
    with pytest.raises(BusError, match="5 send errors"):
        s.check()
    s.stop()


def test_from_config_owns_its_bus(channel, encoder) -> None:
    with can.Bus(interface="virtual", channel=channel, ignore_config=True) as rx:
        s = SetpointStream.from_config(rig_config(channel), [0.005])
        with s:
            _wait(lambda: s.exhausted and s.frames_sent > 2)
        got = _received(rx, encoder)
    assert got["counter"][-1] == 1 and got["disp_cmd"][-1] == pytest.approx(0.005)
    assert s.bus._is_shutdown
    with pytest.raises(ValueError):
        SetpointStream(rx, encoder, [], rate=0.0)


def test_failing_or_nan_producer_freezes_counter(buses, encoder) -> None:
    tx, rx = buses

    def failing():
        yield 0.001
        raise ValueError("signal library broke")

    for source, why in ((failing(), "signal library broke"), (iter([0.001, float("nan")]), "nan")):
        s = SetpointStream(tx, encoder, source, rate=1000.0)
        with s:
            _wait(lambda s=s: s.exhausted and s.frames_sent > 5)
        assert why in (s.producer_error or "") and s.new_setpoints == 1
        got = _received(rx, encoder)
        assert got["counter"][-1] == 1 and got["disp_cmd"][-1] == pytest.approx(0.001)


def test_owned_send_only_bus_does_not_pile_up_received_frames(channel, encoder) -> None:
    """Every bus on a channel gets every frame: an owned stream bus that never read them would
    grow python-can's virtual queue without bound (memory, and GC pauses that stall the
    sender). The stream discards them; a bus it does not own is left alone."""
    config = rig_config(channel)
    with can.Bus(interface="virtual", channel=channel, ignore_config=True) as other:
        s = SetpointStream.from_config(config, iter(lambda: 0.0, 1), rate=1000.0).start()
        try:
            frame = can.Message(arbitration_id=0x101, data=bytes(8), is_extended_id=False)
            for _ in range(3000):
                other.send(frame)
            _wait(lambda: s.discarded_frames >= 3000)
            assert s.bus.recv(0.0) is None  # nothing left queued
            assert s.frames_sent > 0 and s.error is None
        finally:
            s.stop()
        assert s.discarded_frames == 3000
        # a bus the caller owns: its frames stay for the caller to read
        while other.recv(0.0) is not None:  # the first stream's setpoints
            pass
        with can.Bus(interface="virtual", channel=channel, ignore_config=True) as third:
            shared = SetpointStream(other, encoder, iter(lambda: 0.0, 1), rate=1000.0).start()
            try:
                third.send(frame)
                _wait(lambda: shared.frames_sent >= 20)
            finally:
                shared.stop()
            got = other.recv(0.0)
            assert got is not None and got.arbitration_id == 0x101
            assert shared.discarded_frames == 0


def test_stream_freezes_gc_and_restores_on_stop(buses, encoder) -> None:
    import gc

    tx, _ = buses
    before = gc.get_freeze_count()
    s = SetpointStream(tx, encoder, iter(lambda: 0.0, 1), rate=1000.0).start()
    try:
        assert gc.get_freeze_count() > before  # objects alive at start skip full collections
    finally:
        s.stop()
    assert gc.get_freeze_count() == 0


def test_sender_thread_gets_realtime_scheduling_where_permitted(buses, encoder) -> None:
    """Where the OS allows it (root, CAP_SYS_NICE, an rtprio limit) the sender runs SCHED_FIFO;
    elsewhere it says so (None) and keeps normal scheduling; priority=None never asks."""
    import os

    tx, _ = buses
    for priority in (20, None):
        s = SetpointStream(tx, encoder, iter(lambda: 0.0, 1), rate=1000.0, priority=priority)
        with s:
            _wait(lambda s=s: s.frames_sent >= 5)
            policy = os.sched_getscheduler(s._sender.native_id or 0)
            if s.realtime_priority is None:
                assert policy == os.SCHED_OTHER
            else:
                assert priority == s.realtime_priority == 20 and policy == os.SCHED_FIFO
                assert os.sched_getparam(s._sender.native_id or 0).sched_priority == 20
        if priority is None:
            assert s.realtime_priority is None
