"""The setpoint rules as pure steps: the counter follows new setpoints, the heartbeat every frame,
the schedule skips what it missed, a link ends in hold; the codec round-trips the frame."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigdaq.bus.setpoint import (
    HOLD_FRAMES,
    Mode,
    Setpoint,
    SetpointCodec,
    closing,
    next_setpoint,
    next_setpoints,
    next_slot,
    realtime,
)

START = Setpoint(0.0, 0, 0, Mode.HOLD)


def _frames(items, last=START):
    """The frames for ``items`` (a value, or None for no new one), one step each."""
    out = []
    for value in items:
        last = next_setpoint(last, value)
        out.append(last)
    return out


def test_counter_advances_with_each_new_setpoint_heartbeat_with_every_frame() -> None:
    values = list(np.round(np.linspace(-0.01, 0.01, 40), 6))
    got = _frames(values)
    assert [f.counter for f in got] == list(range(1, 41))
    assert [f.heartbeat for f in got] == list(range(1, 41))
    assert [f.displacement for f in got] == pytest.approx(values)


def test_no_new_setpoint_repeats_the_last_value_with_the_counter_frozen() -> None:
    got = _frames([0.001, 0.002, 0.003, *[None] * 30, 0.004])
    stalled = got[3:33]
    assert {f.counter for f in stalled} == {3}  # frozen: the actuator's counter watchdog
    assert {f.displacement for f in stalled} == {0.003}
    assert len({f.heartbeat for f in stalled}) == 30  # the heartbeat goes on
    assert got[-1].counter == 4 and got[-1].displacement == 0.004


def test_counter_and_heartbeat_wrap_at_their_widths() -> None:
    last = next_setpoint(Setpoint(0.0, 65535, 255, Mode.RUN), 0.001)
    assert (last.counter, last.heartbeat) == (0, 0)
    stale = next_setpoint(last)
    assert (stale.counter, stale.heartbeat) == (0, 1)


def test_mode_travels_with_the_frame_and_stays_until_changed() -> None:
    run = next_setpoint(START, 0.002, Mode.RUN)
    assert run.mode == Mode.RUN
    assert next_setpoint(run).mode == Mode.RUN  # a stale frame keeps the mode
    hold = next_setpoint(run, None, Mode.HOLD)  # a mode change alone is no new setpoint
    assert hold.mode == Mode.HOLD and hold.counter == run.counter


def test_schedule_is_absolute_and_skips_missed_periods_without_a_burst() -> None:
    period = 0.002
    assert next_slot(0, 0.0001, period) == (1, 0)  # on time
    assert next_slot(0, 0.0035, period) == (1, 0)  # late by less than a period: no skip
    k, skipped = next_slot(4, 0.0171, period)  # frame 5 was due at 10 ms: 7.1 ms late
    assert (k, skipped) == (8, 3)  # the next frame is due less than a period ago: no burst
    assert 0.0171 - period < k * period < 0.0171
    slots = [next_slot(k, k * period, period)[0] for k in range(10)]
    assert slots == list(range(1, 11))


def test_closing_ends_in_hold_after_a_ramp_to_zero_in_stop_mode() -> None:
    assert closing(-0.004, 500.0) == [(-0.004, Mode.HOLD)] * HOLD_FRAMES
    frames = closing(-5000.0, 50.0, ramp_rate=10_000.0)
    ramp, hold = frames[:-HOLD_FRAMES], frames[-HOLD_FRAMES:]
    assert len(ramp) == 25 and {m for _, m in ramp} == {Mode.STOP}
    values = [v for v, _ in ramp]
    assert values[-1] == 0.0 and np.all(np.diff(values) > 0)  # toward zero, never past it
    assert np.diff(values) == pytest.approx(np.full(24, 200.0))  # 10 kN/s at 50 Hz
    assert hold == [(0.0, Mode.HOLD)] * HOLD_FRAMES
    assert closing(1.0, 50.0, ramp_rate=10_000.0) == [(0.0, Mode.HOLD)] * HOLD_FRAMES


def test_codec_frame_round_trips_the_step(encoder) -> None:
    codec = SetpointCodec(encoder)
    sp = next_setpoint(Setpoint(-0.0123, 41, 7, Mode.HOLD), -0.012345, Mode.RUN)
    msg = codec.frame(*sp, timestamp=12.5)
    assert codec.matches(msg) and msg.timestamp == 12.5 and msg.arbitration_id == 0x050
    got = codec.decode(msg)
    assert got.counter == 42 and got.heartbeat == 8 and got.mode == Mode.RUN
    assert got.displacement == pytest.approx(-0.012345, abs=5e-7)


def test_realtime_scheduling_where_permitted() -> None:
    """Where the OS allows it (root, CAP_SYS_NICE, an rtprio limit) a sender thread gets
    SCHED_FIFO at the priority asked; elsewhere it says so (None) and keeps normal scheduling."""
    seen: dict[str, object] = {}

    def sender() -> None:
        seen["got"] = realtime(20)
        seen["policy"] = os.sched_getscheduler(0)
        seen["priority"] = os.sched_getparam(0).sched_priority

    t = threading.Thread(target=sender)
    t.start()
    t.join()
    if seen["got"] is None:
        assert seen["policy"] == os.SCHED_OTHER
    else:
        assert seen["got"] == seen["priority"] == 20 and seen["policy"] == os.SCHED_FIFO


@given(counter=st.integers(0, 65535), heartbeat=st.integers(0, 255), n=st.integers(1, 600))
def test_a_block_of_new_values_follows_the_one_step_rule(counter, heartbeat, n):
    """next_setpoints (a stepped sender's block) is next_setpoint applied n times, wraps too."""
    s = Setpoint(0.0, counter, heartbeat, Mode.RUN)
    counters, beats = next_setpoints(s, n)
    for i in range(n):
        s = next_setpoint(s, float(i))
        assert (int(counters[i]), int(beats[i])) == (s.counter, s.heartbeat)
