"""Each amplifier kind and framing mode in real time: a short characterisation (tare, compress,
release) through the sequence runner on the real-time virtual rig and against ``rigdaq emulate``
in another process (``udp_multicast``), and the emulator's injected lost, late and duplicate
frames counted by the acquisition in each mode (the ``time`` framing with a drifting clock).

The kinds: the default BRIDGE frames with their counters (``counter``), the counter-less
4 x int16 amplifier (``time``, rigs/amp4-time.yaml), the float32 amplifier released by the
emulator's own SYNC (``sync``, rigs/ampf-sync.yaml) and by rigdaq's (``rigdaq-sync``: the same
rig with ``produce_sync: SYNC``), and the CANopen nodes of rigs/amp-canopen.yaml served by the
emulator (mapping read by SDO, NMT start, TPDOs after each SYNC). 10 Hz with watchdogs 40 times
the real ones, as in the VM (tests/socketcan/test_contract_vcan.py): what is checked is what
each mode decodes and counts, not timing on a shared machine.
"""

from __future__ import annotations

import os
import secrets
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.align import REASON_JOINED, SampleBlock
from rigdaq.config import load_rig
from rigdaq.sequence.drivers import RealtimeDriver
from rigdaq.sequence.runner import Runner
from rigdaq.sim.drivers import SteppedDriver, realtime_driver
from rigdaq.sim.emulator import amplifier_messages

from ..contract import ROOT, Emulated, load, rig_file, sequence

RATE, SCALE = 10.0, 40.0
KINDS = {
    "counter": ("multileaf-spring-only.yaml", None),
    "time": ("amp4-time.yaml", None),
    "sync": ("ampf-sync.yaml", None),
    "rigdaq-sync": ("ampf-sync.yaml", {"produce_sync": "SYNC"}),
}
STEPS = [
    {"tare": {"duration": "2 s"}},
    {"ramp": {"position": "-20 mm", "duration": "2 s"}},
    {"ramp": {"position": "0 mm", "duration": "2 s"}},
]
DRIFT = 2000.0  # [ppm] of the emulated counter-less amplifier's clock
pytestmark = pytest.mark.timeout(300)


def group() -> str:
    """A multicast group of its own (python-can's ``udp_multicast``)."""
    return f"239.{secrets.randbelow(150) + 100}.{secrets.randbelow(250) + 1}.{os.getpid() % 250}"


def kind_rig(tmp: Path, kind: str, interface: str = "udp_multicast") -> Path:
    source, options = {**KINDS, "canopen": ("amp-canopen.yaml", None)}[kind]
    channel = group() if interface == "udp_multicast" else f"twins-{os.getpid()}-{kind}"
    return rig_file(
        tmp, interface, channel, RATE, SCALE, source=ROOT / "rigs" / source, bus_options=options
    )


def characterise(rig_path: Path, tmp: Path, *, virtual: bool):
    """The run's result and the acquisition's link health."""
    rig = load_rig(rig_path)
    driver = realtime_driver(rig) if virtual else RealtimeDriver(rig)
    try:
        result = Runner(rig, load(sequence(tmp, STEPS)), driver, root=tmp / "rec").run()
        assert driver.acquisition is not None
        return result, driver.acquisition.health.snapshot()
    finally:
        driver.close()


def check_characterisation(result, health) -> None:
    counts = {k: health[k] for k in ("missing_frames", "duplicate_frames", "late_frames")}
    assert result.status == "success", (result.reason, counts)
    assert counts == {"missing_frames": {}, "duplicate_frames": {}, "late_frames": {}}
    with h5py.File(result.run.hdf5) as f:
        actuator = f["actuator_force"][:]
        spring = f["loadcell_spring_force"][:]
        x = f["displacement"][:]
        cells = np.array([f[f"cells/{c}/force"][:] for c in f["cells"]])
    ok = np.isfinite(spring)
    assert ok.mean() > 0.95 and np.isfinite(cells[:, ok]).all()
    assert x.min() < -0.015 and actuator.min() < -5e3
    # the 6clcs' spring force (Eq 4.1 + 4.2, from the twin's frames) is the actuator's
    err = spring[ok] - actuator[ok]
    assert np.abs(err).max() < 0.03 * np.abs(actuator).max() + 200.0


@pytest.mark.parametrize("kind", list(KINDS))
def test_characterisation_against_rigdaq_emulate(kind, tmp_path) -> None:
    rig_path = kind_rig(tmp_path, kind)
    emu = Emulated(rig_path)
    try:
        result, health = characterise(rig_path, tmp_path, virtual=False)
    finally:
        summary = emu.stop()
    check_characterisation(result, health)  # a trip in the run would have stopped it
    assert "faults: 0 frames dropped" in summary, summary


@pytest.mark.parametrize("kind", list(KINDS))
def test_characterisation_on_the_realtime_virtual_rig(kind, tmp_path) -> None:
    result, health = characterise(kind_rig(tmp_path, kind, "virtual"), tmp_path, virtual=True)
    check_characterisation(result, health)


def test_stepped_rig_refuses_to_answer_rigdaq_sync_in_one_line(tmp_path) -> None:
    from rigdaq.errors import ConfigError

    rig = load_rig(kind_rig(tmp_path, "rigdaq-sync", "virtual"))
    driver = SteppedDriver(rig, channel=f"twins-stepped-{os.getpid()}")
    try:
        with pytest.raises(ConfigError, match=r"produce_sync.*in real time"):
            driver.advance(np.zeros(3))
    finally:
        driver.close()


@pytest.mark.parametrize("kind", [*KINDS, "canopen"])
def test_emulated_lost_late_and_duplicate_frames_are_counted(kind, tmp_path) -> None:
    """Three samples of the front amplifier lost, one frame 1.5 s late, two sent twice: each
    counted once. A late frame with a counter is counted late (its sample was emitted without
    it); without one (SYNC, time, CANopen TPDOs after a SYNC) it lands in a later sample: a gap
    in its own, a duplicate there."""
    rig_path = kind_rig(tmp_path, kind)
    rig = load_rig(rig_path)
    front = amplifier_messages(rig)["front"]
    first = front[0]
    faults = [
        "--fault=amplifier-stop:at=2,for=0.3",
        "--fault=late:at=2.5,by=1.5",
        "--fault=duplicate:at=3,count=2",
    ]
    drift = [f"--clock-drift={DRIFT:g}"] if kind == "time" else []
    emu = Emulated(rig_path, *faults, *drift)
    acq = Acquisition(rig.can, horizon=8).start()  # 0.8 s: the late frame comes after it
    blocks = []
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 6.0:
            time.sleep(0.2)
            blocks.append(acq.poll().samples)
        summary = emu.stop()  # the emulator first: its last sample complete
        time.sleep(0.3)
        blocks.append(acq.poll(flush=True).samples)
    finally:
        acq.stop()
    s = SampleBlock.concatenate(blocks, acq.columns)
    h = acq.health.snapshot()
    assert f"{3 * len(front)} frames dropped, 2 duplicated, 1 delayed" in summary, summary
    timed = kind in ("sync", "rigdaq-sync", "time", "canopen")
    member = f"rig/{first}"
    missing = {f"rig/{m}": 3 for m in front}
    missing[member] += 1
    assert h["missing_frames"] == missing
    assert h["duplicate_frames"] == {member: 2 + timed}
    assert h["late_frames"] == ({} if timed else {member: 1})
    assert h["frames_lost"] == sum(missing.values())
    # joining the running emulator may cut its first sample: left out, never counted lost
    joined = (REASON_JOINED, "before the first SYNC")
    assert [k for k in h["rejected_frames"] if not k.endswith(joined)] == []
    assert len(s) > 45 and np.array_equal(s.sample, np.arange(s.sample[0], s.sample[-1] + 1))
    if kind == "time":
        drift_ppm = h["clock_drift_ppm"]
        assert len(drift_ppm) == 4  # the three amplifier messages and ACTUATOR_FB
        assert all(abs(v - DRIFT) < 300.0 for v in drift_ppm.values()), (drift_ppm, summary)
    if kind == "rigdaq-sync":
        assert h["messages"]["SYNC"] >= len(s)


def test_canopen_nodes_characterised_against_rigdaq_emulate(tmp_path) -> None:
    """The CANopen kind (rigs/amp-canopen.yaml): ``rigdaq emulate`` serves both nodes (SDO
    server over the EDS, NMT, heartbeat, TPDOs after its SYNC); rigdaq reads their mapping by
    SDO, starts them by NMT and characterises the spring through them."""
    source = ROOT / "rigs" / "amp-canopen.yaml"
    rig_path = rig_file(tmp_path, "udp_multicast", group(), RATE, SCALE, source=source)
    emu = Emulated(rig_path)
    try:
        result, health = characterise(rig_path, tmp_path, virtual=False)
    finally:
        summary = emu.stop()
    check_characterisation(result, health)
    assert "faults: 0 frames dropped" in summary, summary
    nodes = health["canopen"]
    assert sorted(nodes) == ["AMP1", "AMP2"]
    for node in nodes.values():
        mapped = [t for t in node["tpdos"] if "disabled" not in t]
        assert node["fault"] is None and node["heartbeats"] > 0 and len(mapped) == 3
