"""The virtual rig on a bus: frames per sample, determinism, setpoints and trips over CAN."""

from __future__ import annotations

import time

import can
import numpy as np
import pytest

from rigdaq.sim.loopback import SimLoop
from rigdaq.sim.rig import VirtualRig

IDS = [0x080, 0x101, 0x102, 0x103, 0x111, 0x112, 0x113]


def frames_of(rig_cfg, truth, channel, n):
    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    try:
        rig = VirtualRig(truth, tx, dbc=rig_cfg.can.buses[0].dbc, start_time=100.0)
        rig.step(n)
        out = []
        while (m := rx.recv(0)) is not None:
            out.append(m)
        return out
    finally:
        rx.shutdown()
        tx.shutdown()


def test_one_frame_per_device_per_sample_with_one_counter(rig, truth, channel):
    frames = frames_of(rig, truth, channel, 5000)
    assert len(frames) == 7 * 5000
    assert [m.arbitration_id for m in frames[:7]] == IDS
    counters = np.array([int.from_bytes(bytes(m.data[6:8]), "little") & 0xFFF for m in frames])
    assert np.array_equal(counters, np.repeat(np.arange(5000) % 4096, 7))
    stamps = np.array([m.timestamp for m in frames[::7]])
    assert stamps == pytest.approx(100.0 + np.arange(5000) / 500.0)


def test_stepped_mode_is_deterministic(rig, truth, channel):
    a = frames_of(rig, truth, channel + "a", 300)
    b = frames_of(rig, truth, channel + "b", 300)
    assert [bytes(m.data) for m in a] == [bytes(m.data) for m in b]


def test_setpoints_over_the_bus_move_the_actuator_and_a_lost_heartbeat_trips(rig, channel):
    with SimLoop(rig, channel=channel) as loop:
        loop.drive(np.linspace(0, -0.02, 50))  # 20 mm in 1 s: 20 mm/s
        loop.drive([-0.02] * 20)
        moving = loop.all_truth()
        loop.step(100)  # no frames: heartbeat lost
        s = loop.collect()
        t = loop.all_truth()
    assert moving.displacement[-1] == pytest.approx(-0.02, abs=1e-5)
    trip = int(np.argmax(t.tripped))
    last_setpoint = len(moving) - 10
    assert 25 <= trip - last_setpoint <= 26  # first sample more than 50 ms after the last frame
    assert np.array_equal(s["ACTUATOR_FB.tripped"] == 1, t.tripped)
    assert np.all(s["ACTUATOR_FB.ready"][t.tripped] == 0)


def test_stale_setpoints_trip_on_the_counter(rig, channel):
    with SimLoop(rig, channel=channel, every=5) as loop:
        loop.drive(np.linspace(0, -0.005, 20))
        for _ in range(30):  # heartbeat alive, counter frozen: a hung control loop
            loop.setpoints.send(-0.005, advance=False)
            loop.truth.append(loop.rig.step(5))
        t = loop.all_truth()
    assert t.tripped[-1] and loop.rig.servo.trip_reason == "counter"


def test_from_rig_and_real_time_mode(rig, channel):
    cfg = rig.can.buses[0]
    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    try:
        vr = VirtualRig.from_rig(rig, tx)
        assert vr.sample_rate == rig.can.sample_rate and cfg.dbc.name == "rigdaq.dbc"
        with vr:
            vr.start()
            time.sleep(0.2)
            assert vr.running
            with pytest.raises(RuntimeError):
                vr.step(1)
        assert not vr.running and vr.sample > 0 and vr.frames_sent == 7 * vr.sample
        got = 0
        while rx.recv(0) is not None:
            got += 1
        assert got == vr.frames_sent
    finally:
        rx.shutdown()
        tx.shutdown()


def test_lockstep_setpoint_bus_keeps_no_frames(rig, channel):
    """The stepped loop's setpoint bus only sends; every rig frame reaches it too (a virtual
    channel copies each frame to every bus) and is discarded, never piled up in memory."""
    from rigdaq.bus.open import discard_received

    with SimLoop(rig, channel=channel) as loop:
        loop.hold(100)
        loop.drive([-0.0001 * k for k in range(60)])
        sp = loop.setpoints
        left = discard_received(sp.bus)
        assert left < 7 * sp.every + 7  # at most the frames since the last setpoint
        assert sp.discarded_frames + left == len(IDS) * loop.rig.sample
        assert loop.collect().complete.all()  # the acquisition still got everything
