"""Calibration on the hardware path on real SocketCAN, as separate processes: ``rigdaq emulate
rigs/calibration.yaml --cell L4`` on vcan0 in one process, ``rigdaq calibrate L4`` (no
``--virtual``) in another (and its setpoint sender in a third).

The rig file is tests/calibrate/hardware.py's (one check cycle, the short history, no shakedown
needed) at ``RATE`` = 10 Hz, 40 frames/s in all, with the simulated actuator's watchdogs
``SCALE`` = 40 times the real ones, for the reasons of tests/socketcan/test_contract_vcan.py:
the VM of scripts/vcan-run runs Python 50-75 times slower than the host. What is checked is the
behaviour (the procedure runs through, E as the emulated cell's, no trip, the session ends in
hold), not timing. ``--dry-run`` spares the VM the report's plots (minutes of matplotlib there):
the files and the record of a hardware calibration are checked on the host
(tests/calibrate/test_hardware.py), from the same code.
"""

import re

import pytest

from rigdaq.config.calrig import load_calibration_rig

from ..calibrate.hardware import calrig_file, true_modulus
from ..contract import Emulated, Proc

RATE, SCALE = 10.0, 40.0
HANG = 900.0  # [s] bounds against a hang only (three Python processes start in the VM)
pytestmark = pytest.mark.timeout(1800)


def test_calibrate_against_the_emulated_calibration_rig_on_vcan0(vcan_channel, tmp_path):
    rig = calrig_file(tmp_path, "socketcan", vcan_channel, RATE, SCALE)
    with (
        Emulated(rig, "--cell", "L4", timeout=HANG) as emu,
        Proc("calibrate", "L4", "--rig", str(rig), "--dry-run") as proc,
    ):
        assert proc.proc.wait(HANG) == 0, proc.lines
        proc.stop()
        emu.wait_for("released: the link fell silent in hold", HANG)
        assert emu.trips() == []
        emu.stop(HANG)
    assert any("[not written (dry run)]" in ln for ln in proc.lines), proc.lines
    (shown,) = [m for ln in proc.lines if (m := re.match(r"  E (\d+\.\d+) GPa", ln))]
    err = abs(float(shown[1]) * 1e9 / true_modulus("L4") - 1.0) * 39639.0
    calrig = load_calibration_rig(rig)
    assert err < calrig.procedure.zero_return_tolerance, proc.lines
