"""The servo model: ramp following within lag and rate limit, watchdog trips, hold and re-arm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.config.truth import ActuatorTruth
from rigdaq.sim.actuator import HOLD, RUN, STOP, Servo, Setpoint

RATE = 500.0
DT = 1.0 / RATE
P = ActuatorTruth()  # tau 15 ms, 0.25 m/s, 50 ms heartbeat, 100 ms counter


def run(servo: Servo, commands, mode=RUN, start=0, heartbeat=True, advance=True):
    """One setpoint per sample (as the 500 Hz stream sends); returns positions."""
    out = []
    for i, c in enumerate(commands):
        k = start + i
        servo.receive(
            Setpoint(c, k if advance else start, k % 256 if heartbeat else 0, mode), k * DT
        )
        out.append(servo.step(k * DT))
    return np.array(out)


def test_ramp_lag_settles_to_the_closed_form():
    r = -0.05  # m/s, below the rate limit
    servo = Servo(P, RATE)
    n = 500
    cmd = r * DT * np.arange(n)
    x = run(servo, cmd)
    lag = cmd - x
    # x_k = x_(k-1) + a (c_k - x_(k-1)) with c_k = r k dt settles to e = r dt (1 - a) / a
    a = 1 - math.exp(-DT / P.time_constant)
    e_ss = r * DT * (1 - a) / a
    assert lag[-1] == pytest.approx(e_ss, rel=1e-6)
    assert abs(e_ss) == pytest.approx(abs(r) * (P.time_constant - DT / 2), rel=0.01)
    assert np.all(np.abs(lag) <= abs(e_ss) * (1 + 1e-9))


def test_fast_ramp_moves_at_the_rate_limit():
    servo = Servo(P, RATE)
    cmd = -1.0 * DT * np.arange(200)  # 1 m/s, four times the limit
    x = run(servo, cmd)
    v = np.diff(x) / DT
    assert np.all(np.abs(v) <= P.rate_limit * (1 + 1e-12))
    assert v[-50:] == pytest.approx(-P.rate_limit, rel=1e-12)


def test_step_response_is_first_order():
    servo = Servo(P, RATE)
    x = run(servo, [-0.001] * 50)
    k = np.arange(1, 51)
    assert x == pytest.approx(-0.001 * (1 - np.exp(-k * DT / P.time_constant)), rel=1e-9)


def test_heartbeat_stop_trips_after_50_ms_and_holds():
    servo = Servo(P, RATE)
    run(servo, np.linspace(0, -0.01, 100))
    t_last = 99 * DT
    held = None
    for k in range(100, 200):
        servo.step(k * DT)
        if servo.tripped:
            held = servo.position
            assert 0.05 < k * DT - t_last <= 0.05 + DT + 1e-12
            break
    assert servo.trip_reason == "heartbeat" and servo.status.tripped and not servo.status.ready
    for k in range(200, 400):
        servo.step(k * DT)
    # safe hold: the lag's residual motion decays, then the position stays
    assert abs(servo.position - held) < 1e-3
    assert servo.position == pytest.approx(servo.step(400 * DT), abs=1e-12)


def test_frozen_counter_with_live_heartbeat_trips_in_run_mode():
    servo = Servo(P, RATE)
    run(servo, [-0.001] * 50)
    run(servo, [-0.002] * 100, start=50, advance=False)  # counter stuck, heartbeat alive
    assert servo.tripped and servo.trip_reason == "counter"


def test_counter_trip_time():
    servo = Servo(P, RATE)
    run(servo, [-0.001] * 10)
    for k in range(10, 200):
        servo.receive(Setpoint(-0.001, 9, k % 256, RUN), k * DT)
        servo.step(k * DT)
        if servo.tripped:
            assert 0.1 < k * DT - 9 * DT <= 0.1 + DT + 1e-12
            break
    assert servo.trip_reason == "counter"


def test_frozen_counter_is_fine_in_hold_and_stop_modes():
    for mode in (HOLD, STOP):
        servo = Servo(P, RATE)
        run(servo, [-0.001] * 300, mode=mode, advance=False)
        assert not servo.tripped


def test_hold_keeps_position_silence_in_hold_releases_and_rearm_needs_hold():
    servo = Servo(P, RATE)
    run(servo, [-0.01] * 200)
    here = servo.position
    x = run(servo, [-0.05] * 100, mode=HOLD, start=200)
    assert x == pytest.approx(here, abs=1e-9)
    for k in range(300, 400):  # the link falls silent in hold: released, not tripped
        servo.step(k * DT)
    assert not servo.tripped and servo.released and servo.position == pytest.approx(here)
    run(servo, [-0.01] * 10, mode=RUN, start=400)  # the next frame re-arms the watchdogs
    assert not servo.released
    for k in range(410, 500):  # heartbeat lost while following: a trip
        servo.step(k * DT)
    assert servo.tripped and servo.trip_reason == "heartbeat"
    run(servo, [-0.05] * 20, mode=RUN, start=400)  # run frames do not re-arm
    assert servo.tripped
    run(servo, [-0.05] * 2, mode=HOLD, start=420)
    assert not servo.tripped and servo.mode == HOLD
    x = run(servo, [-0.02] * 300, mode=RUN, start=422)
    assert x[-1] == pytest.approx(-0.02, abs=1e-6)


def test_interlock_holds_and_is_reported():
    servo = Servo(P, RATE)
    run(servo, [-0.01] * 100)
    servo.set_interlock(True)
    here = servo.position
    x = run(servo, [-0.05] * 100, start=100)
    assert np.abs(x - here).max() < 1e-3
    assert servo.bits == (0, 1, 0)
    servo.set_interlock(False)
    assert servo.bits == (1, 0, 0)


def test_watchdog_not_armed_before_first_setpoint():
    servo = Servo(P, RATE)
    for k in range(1000):
        servo.step(k * DT)
    assert not servo.tripped and servo.position == 0.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.3, 0.3), min_size=5, max_size=80))
def test_rate_and_stroke_limits_always_hold(commands):
    servo = Servo(P, RATE)
    x = run(servo, np.repeat(commands, 5))
    steps = np.abs(np.diff(np.concatenate([[0.0], x])))
    assert np.all(steps <= P.rate_limit * DT * (1 + 1e-9))
    assert np.all((x >= P.stroke[0]) & (x <= P.stroke[1]))
