"""``rigdaq emulate``'s emulator: fault specs, the schedule, faults fired by a signal, and the
event lines an operator (or a test in another process) reads."""

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from rigdaq.config import load_rig
from rigdaq.errors import ConfigError
from rigdaq.sim.emulator import Emulator, Interlock, parse_fault
from rigdaq.sim.faults import (
    BusOff,
    DelayFrames,
    DropFrames,
    DuplicateFrames,
    RandomDrops,
    Stall,
)

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
_n = itertools.count()


def test_fault_specs_build_the_faults_at_the_sample_clock():
    assert parse_fault("stall:at=2,for=0.1").build(0, 500.0) == [Stall(1000, 50)]
    assert parse_fault("bus-off:at=1,for=0.2").build(10, 500.0) == [BusOff(510, 100)]
    (drops,) = parse_fault("drops:at=1,for=2,probability=0.5").build(0, 100.0)
    assert drops == RandomDrops(0.5, 100, 200)
    assert parse_fault("interlock:at=0.5").build(0, 500.0) == [Interlock(250, 1 << 40)]
    front = parse_fault("amplifier-stop:at=1,amplifier=rear").build(0, 500.0)
    assert front == [DropFrames(m, 500, 1 << 40) for m in ("BRIDGE_R1", "BRIDGE_R2", "BRIDGE_R3")]
    assert parse_fault("duplicate:at=1,count=3").build(0, 10.0) == [
        DuplicateFrames("BRIDGE_F1", 10, 3)
    ]
    late = parse_fault("late:at=1,by=0.5,message=ACTUATOR_FB").build(5, 10.0)
    assert late == [DelayFrames("ACTUATOR_FB", 15, 1, 5)]
    amp4 = {"front": ("AMP4_1", "AMP4_2"), "rear": ("AMP4_2", "AMP4_3")}
    assert parse_fault("late:at=1").build(0, 10.0, amp4) == [DelayFrames("AMP4_1", 10, 1, 20)]
    stop = parse_fault("amplifier-stop:amplifier=rear,for=1").build(0, 10.0, amp4)
    assert stop == [DropFrames("AMP4_2", 0, 10), DropFrames("AMP4_3", 0, 10)]


def test_amplifier_messages_of_a_twin_rig():
    from rigdaq.sim.emulator import amplifier_messages

    amp4 = amplifier_messages(load_rig(ROOT / "rigs" / "amp4-time.yaml"))
    assert amp4 == {"front": ("AMP4_1", "AMP4_2"), "rear": ("AMP4_2", "AMP4_3")}
    bridges = amplifier_messages(load_rig(RIG))
    assert bridges == {"front": ("BRIDGE_F1", "BRIDGE_F2", "BRIDGE_F3"), "rear": REAR}


REAR = ("BRIDGE_R1", "BRIDGE_R2", "BRIDGE_R3")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"faults": [parse_fault("late:message=NOPE")]}, "message: got 'NOPE', expected a messa"),
        ({"on_signal": [parse_fault("duplicate:message=X")]}, "message: got 'X'"),
        ({"clock_drift": 2e4}, "--clock-drift: got 20000.0, expected at most 10000 ppm"),
    ],
)
def test_a_bad_emulator_option_is_a_one_line_error(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        Emulator(load_rig(RIG), channel=f"test-emulator-bad-{os.getpid()}-{next(_n)}", **kwargs)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("melt:at=1", "got 'melt', expected one of drops, stall"),
        ("stall:at=x", "numbers for at, for"),
        ("stall:when=1", "key=value with key in"),
        ("stall:at=-1", "at >= 0 and for >= 0"),
    ],
)
def test_a_bad_fault_spec_is_a_one_line_error(spec, message):
    with pytest.raises(ConfigError, match=message):
        parse_fault(spec)


def test_scheduled_interlock_and_a_signalled_stall_are_applied_and_reported():
    rig = load_rig(RIG)
    emu = Emulator(
        rig,
        channel=f"test-emulator-{os.getpid()}-{next(_n)}",
        faults=[parse_fault("interlock:at=0.2,for=0.2")],
        on_signal=[parse_fault("stall:for=0.1")],
    ).start()
    listener = can.Bus(interface="virtual", channel=emu.bus_cfg.channel)
    try:
        emu.run(lambda: False, duration=0.6)
        emu.fire()
        emu.run(lambda: False, duration=0.4)
    finally:
        emu.close()
        listener.shutdown()
    text = "\n".join(emu.events)
    assert "interlock open: actuator holds, not ready" in text and "interlock closed" in text
    assert "signal: injecting stall:for=0.1" in text
    assert emu.rig.fault_log.silent_samples >= 45  # 50 samples at 500 Hz, the last may be due
    assert f"{emu.rig.fault_log.frames_dropped} frames dropped" in emu.summary()


def test_each_signal_fires_its_faults_on_whole_samples_while_the_rig_simulates():
    """The signal's faults count from the next sample in the same step as they are scheduled:
    a block simulated in between would miss them (on vcan0 in CI, 1 duplicate of 2 went out).
    A switch interval of 1 us hands the GIL to the rig's thread in that gap."""
    emu = Emulator(
        load_rig(RIG),
        channel=f"test-emulator-fire-{os.getpid()}-{next(_n)}",
        on_signal=[parse_fault("duplicate:count=2")],
    ).start()
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        for _ in range(40):
            emu.fire()
            time.sleep(0.013)  # > the 2 samples of each at 500 Hz
        time.sleep(0.05)
    finally:
        sys.setswitchinterval(interval)
        emu.close()
    assert emu.rig.fault_log.duplicated == {"BRIDGE_F1": 80}


def test_the_command_fires_its_signal_faults_on_sigusr1_and_ends_on_sigterm(spawn):
    proc = spawn(
        [sys.executable, "-m", "rigdaq.cli", "emulate", str(RIG), "--channel",
         f"test-emulate-cmd-{os.getpid()}", "--on-signal", "errors:count=3"],
        stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    first = proc.stdout.readline()
    assert "at 500 Hz (SIGUSR1: errors:count=3)" in first
    proc.send_signal(signal.SIGUSR1)
    assert "signal: injecting errors:count=3" in proc.stdout.readline()
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out = proc.stdout.read()
    assert proc.wait(20) == 0
    assert "3 error frames" in out
