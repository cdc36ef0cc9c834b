"""The setpoint sender in its own process: the counter follows the values put, the heartbeat every
frame, every frame comes back for the recorder, and it stops when its parent dies."""

import itertools
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rigdaq.bus.open import open_bus
from rigdaq.bus.sender import SetpointProcess, open_sender
from rigdaq.bus.setpoint import Mode, SetpointCodec, next_setpoint
from rigdaq.config import load_rig
from rigdaq.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
_n = itertools.count(1)


def bus_config():
    rig = load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")
    channel = f"239.74.{os.getpid() % 200 + 1}.{next(_n) + 200}"
    return replace(rig.can.bus("rig"), interface="udp_multicast", channel=channel)


def test_counter_follows_the_values_and_every_frame_comes_back():
    sender = SetpointProcess(bus_config(), rate=500.0, capacity=64).start()
    try:
        for k in range(40):
            while not sender.put(-0.001 * (k + 1), Mode.RUN):
                time.sleep(0.001)
        time.sleep(0.3)  # the values go out, then stale frames with the counter frozen
        sent = sender.take_sent()
    finally:
        sender.stop()
    sp = [sender.codec.decode(m) for m in sent]
    counters = np.array([s.counter for s in sp])
    assert counters.max() == 40 and np.all(np.diff(counters) >= 0)
    new = np.flatnonzero(np.diff(counters) == 1) + 1
    assert [sp[i].displacement for i in new[:3]] == pytest.approx([-0.001, -0.002, -0.003])
    assert np.all(np.diff([s.heartbeat for s in sp]) % 256 == 1)  # every frame
    assert sp[-1].mode == Mode.RUN and sender.stale_frames > 100
    assert sender.frames_sent >= len(sent) and sender.sent_lost == 0
    t = np.array([m.timestamp for m in sent])
    assert np.median(np.diff(t)) == pytest.approx(0.002, abs=3e-4)
    for prev, got in itertools.pairwise(sp):  # every frame is the rules' next step
        new = got.displacement if got.counter != prev.counter else None
        assert next_setpoint(prev, new, got.mode) == got


def test_the_frames_go_out_on_the_bus_with_the_dbc_id():
    cfg = bus_config()
    rx = open_bus(cfg)  # its own group only: other suites' links on this host stay out
    sender = SetpointProcess(cfg, rate=200.0).start()
    try:
        sender.put(-0.005, Mode.HOLD)
        msgs = [rx.recv(1.0) for _ in range(20)]
    finally:
        sender.stop()
        rx.shutdown()
    codec = SetpointCodec(cfg.dbc)
    got = [codec.decode(m) for m in msgs if m is not None and codec.matches(m)]
    assert len(got) == 20 and got[-1].displacement == pytest.approx(-0.005)
    assert got[-1].mode == Mode.HOLD


def test_a_dead_parent_stops_the_heartbeat(spawn):
    cfg = bus_config()
    code = (
        "import os, sys, time\n"
        "from dataclasses import replace\n"
        "from rigdaq.config import load_rig\n"
        "from rigdaq.bus.sender import SetpointProcess\n"
        f"rig = load_rig({str(ROOT / 'rigs' / 'multileaf-spring-only.yaml')!r})\n"
        f"cfg = replace(rig.can.bus('rig'), interface='udp_multicast', channel={cfg.channel!r})\n"
        "SetpointProcess(cfg, rate=200.0).start()\n"
        "print('sending', flush=True)\n"
        "time.sleep(0.5)\n"
        "os._exit(0)\n"  # no stop(): as if killed
    )
    rx = open_bus(cfg)  # its own group only (other tests of the machine use theirs)
    try:
        proc = spawn([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None and proc.stdout.readline() == "sending\n"
        proc.wait(30)
        proc.stdout.close()
        died = time.time()
        last = died
        while (m := rx.recv(0.3)) is not None:
            last = m.timestamp
    finally:
        rx.shutdown()
    assert last - died < 0.1  # no frame 100 ms after the parent died


def test_the_sender_refuses_more_than_its_capacity_and_the_in_process_virtual_bus():
    rig = load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")
    cfg = replace(rig.can, buses=(bus_config(),))
    sender = open_sender(cfg, 0.04)  # not started: nothing is consumed
    try:
        accepted = sum(sender.put(0.0, Mode.RUN) for _ in range(40))
    finally:
        sender.stop()
    assert accepted == 20  # 40 ms at 500 Hz
    with pytest.raises(ConfigError, match=r"interface: got 'virtual'.*a process of its own"):
        open_sender(rig.can, 0.08, source=rig.path)
