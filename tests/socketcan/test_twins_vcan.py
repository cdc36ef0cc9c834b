"""The amplifier twins as a separate process on real SocketCAN vcan0: ``rigdaq emulate`` of each
amplifier kind, and a short characterisation (tare, compress, release) through the sequence
runner in this process, with two frames sent twice on SIGUSR1 mid-run, counted (every kind).

One test for the kinds (one VM boot): the counter-less 4 x int16 amplifier framed by time on the
emulator's clock, the float32 amplifier released by its own SYNC, and the same released by
rigdaq's SYNC (``produce_sync``), and the two CANopen nodes of rigs/amp-canopen.yaml (mapping
read by SDO, NMT start, TPDOs after the emulator's SYNC). 5 Hz with watchdogs 40 times the real
ones: the VM runs Python 50-75 times slower than the host (docs/vcan.md), and the time framing
needs each sample's frames within half a period of its slot. The counter kind runs in
tests/socketcan/test_contract_vcan.py; lost and late frames are counted on the host
(tests/sim/test_twins_emulated.py).
"""

from __future__ import annotations

import re
import signal

import h5py
import numpy as np
import pytest

from rigdaq.config import load_rig
from rigdaq.sequence.drivers import RealtimeDriver
from rigdaq.sequence.runner import Runner
from rigdaq.sim.emulator import amplifier_messages

from ..contract import ROOT, Emulated, load, rig_file, sequence

RATE, SCALE = 5.0, 40.0
KINDS = {
    "time": ("amp4-time.yaml", None),
    "sync": ("ampf-sync.yaml", None),
    "rigdaq-sync": ("ampf-sync.yaml", {"produce_sync": "SYNC"}),
    "canopen": ("amp-canopen.yaml", None),
}
STEPS = [
    {"tare": {"duration": "3 s"}},
    {"ramp": {"position": "-20 mm", "duration": "3 s"}},
    {"ramp": {"position": "0 mm", "duration": "3 s"}},
]
HANG = 600.0  # [s] bounds against a hang only (imports alone take a minute in the VM)
pytestmark = pytest.mark.timeout(1800)


def _characterise(tmp, kind, channel, interface="socketcan"):
    source, options = KINDS[kind]
    path = rig_file(
        tmp, interface, channel, RATE, SCALE, source=ROOT / "rigs" / source, bus_options=options
    )
    rig = load_rig(path)
    fired = []
    with Emulated(path, "--on-signal=duplicate:count=2", timeout=HANG) as emu:

        def fire(p):
            if p.step.index == 1 and p.step_time > 1.0 and not fired:
                fired.append(emu.proc.send_signal(signal.SIGUSR1))

        driver = RealtimeDriver(rig)
        try:
            seq = load(sequence(tmp, STEPS))
            result = Runner(rig, seq, driver, root=tmp / f"rec-{kind}", progress=fire).run()
            assert driver.acquisition is not None
            health = driver.acquisition.health.snapshot()
        finally:
            driver.close()
        summary = emu.stop(HANG)
    return rig, result, health, summary


def test_each_amplifier_kind_characterised_against_rigdaq_emulate_on_vcan0(vcan_channel, tmp_path):
    check_kinds(tmp_path, vcan_channel)


def _late_blocks(summary: str) -> int:
    """The emulator's own count of samples it sent over half a period late (its summary)."""
    m = re.search(r"late blocks (\d+)", summary)
    return int(m.group(1)) if m else 0


def check_kinds(tmp_path, channel, interface="socketcan"):
    for kind in KINDS:
        rig, r, h, summary = _characterise(tmp_path, kind, channel, interface)
        if r.status != "success" and _late_blocks(summary):
            # The emulator itself missed its clock (the VM's TCG emulation held it off: CI
            # once, 'late blocks 1' and the run stopped on link loss, as it must): that is the
            # test machine's fault, not rigdaq's, so the kind is run once more, and must pass.
            rig, r, h, summary = _characterise(tmp_path, kind, channel, interface)
        first = f"rig/{amplifier_messages(rig)['front'][0]}"
        assert r.status == "success", (kind, r.reason, summary)
        assert "2 duplicated" in summary, (kind, summary)
        assert h["duplicate_frames"] == {first: 2}, (kind, h["duplicate_frames"])
        assert h["missing_frames"] == {} and h["late_frames"] == {}, (kind, h)
        with h5py.File(r.run.hdf5) as f:
            actuator, spring = f["actuator_force"][:], f["loadcell_spring_force"][:]
        ok = np.isfinite(spring)
        assert ok.mean() > 0.95 and actuator.min() < -5e3, kind
        assert np.abs(spring[ok] - actuator[ok]).max() < 0.03 * np.abs(actuator).max() + 200.0
        if kind == "rigdaq-sync":
            assert h["messages"]["SYNC"] >= r.samples
        if kind == "time":
            assert set(h["clock_drift_ppm"]) == {f"rig/AMP4_{i}" for i in (1, 2, 3)} | {
                "rig/ACTUATOR_FB"
            }
