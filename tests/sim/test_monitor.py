"""``rigdaq monitor --virtual``: live view and summary, no loss, dropped display updates only; the
virtual rig runs as ``rigdaq emulate`` in its own process and the setpoints from the sender's."""

from __future__ import annotations

import io
import os
import re
import time

from rigdaq.commands.monitor import Display, main


def test_monitor_virtual_sine_summary(capsys):
    policy = os.sched_getscheduler(0)
    rc = main(
        [
            "rigs/multileaf-spring-only.yaml",
            "--virtual",
            "--drive",
            "sine",
            "--duration",
            "3",
            "--period",
            "2",
            "--amplitude",
            "5",
            "--refresh",
            "2",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert os.sched_getscheduler(0) == policy  # the view's real-time priority ends with it
    assert "summary: multileaf-spring-only" in out and "samples lost 0" in out
    # The view joins and leaves a rig that keeps sending: the first and the last sample can be
    # cut (its other frames sent before the socket joined, or after the view stopped), and
    # are counted as missing frames today (about 1 view in 12 here; docs/hardware-path.md).
    # At most one sample of 7 frames at each edge; nothing in between.
    lost = int(re.search(r"frames lost (\d+)", out).group(1))
    missing = [int(m) for m in re.findall(r"link: missing (\d+)", out)]
    assert lost <= 2 * 7 and max(missing) <= 7, out
    assert "6clc     Fx [N]" in out and "bus load" in out
    # no assertion on trips: on a starved CPU the rig's processes may really miss 50 ms, and
    # then the virtual actuator trips exactly as the real one must (bench/bench_live_load.py
    # measures it under load)
    assert "actuator tripped in" in out
    sent = re.search(r"setpoints: (\d+) frames sent, largest gap ([\d.]+) ms", out)
    assert sent is not None and int(sent.group(1)) > 0.8 * 3 * 500  # the whole view at 500 Hz


class SlowTerminal(io.StringIO):
    def write(self, s: str) -> int:
        time.sleep(0.05)
        return super().write(s)


def test_a_slow_terminal_drops_updates_not_work():
    d = Display(SlowTerminal(), clear=False)
    t0 = time.perf_counter()
    for i in range(200):
        d.offer(f"update {i}")
    offered = time.perf_counter() - t0
    d.close()
    assert offered < 0.5  # offering never waits for the terminal
    assert d.shown + d.dropped <= 200 and d.dropped > 100


def test_trip_note_names_the_watchdog_and_survives_a_rearm():
    import numpy as np

    from rigdaq.commands.monitor import trip_note
    from rigdaq.config.truth import ActuatorTruth
    from rigdaq.sim.actuator import Servo, Setpoint

    servo = Servo(ActuatorTruth(), 500.0)
    assert trip_note(servo) is None
    for k, x in enumerate(np.linspace(0.0, -0.01, 50)):
        servo.receive(Setpoint(float(x), k, k % 256, 1), k / 500.0)
        servo.step(k / 500.0)
    for k in range(50, 100):  # the sender falls silent
        servo.step(k / 500.0)
    assert servo.tripped
    servo.receive(Setpoint(-0.01, 50, 77, 0), 0.2)  # a hold frame re-arms
    servo.step(0.2)
    assert not servo.tripped
    note = trip_note(servo)
    assert note is not None
    assert "tripped 1 time(s)" in note and "heartbeat watchdog" in note and "50 ms" in note
