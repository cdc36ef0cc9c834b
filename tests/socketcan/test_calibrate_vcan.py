"""Calibration on the hardware path on real SocketCAN, as separate processes: ``rigdaq emulate
rigs/calibration.yaml --cell L4`` on vcan0 in one process, ``rigdaq calibrate L4`` (no
``--virtual``) in another (and its setpoint sender in a third).

The rig file is tests/calibrate/hardware.py's (one check cycle, the short history, no shakedown
needed) at ``RATE`` = 10 Hz, 40 frames/s in all, with the simulated actuator's watchdogs
``SCALE`` = 40 times the real ones, for the reasons of tests/socketcan/test_contract_vcan.py:
the VM of scripts/vcan-run runs Python 50-75 times slower than the host. What is checked is the
behaviour (the procedure runs to its record, E as the emulated cell's, no trip, the session ends
in hold), not timing.
"""

import pytest

from rigdaq.config.calibration import load_calibration
from rigdaq.config.calrig import load_calibration_rig

from ..calibrate.hardware import calrig_file, true_modulus
from ..contract import Emulated, Proc

RATE, SCALE = 10.0, 40.0
HANG = 900.0  # [s] bounds against a hang only (three Python processes start in the VM)
pytestmark = pytest.mark.timeout(1800)


def test_calibrate_against_the_emulated_calibration_rig_on_vcan0(vcan_channel, tmp_path):
    rig = calrig_file(tmp_path, "socketcan", vcan_channel, RATE, SCALE)
    emu = Emulated(rig, "--cell", "L4", timeout=HANG)
    try:
        proc = Proc("calibrate", "L4", "--rig", str(rig), "--out", str(tmp_path / "rec"))
        assert proc.proc.wait(HANG) == 0, proc.lines
        proc.stop()
        emu.wait_for("released: the link fell silent in hold", HANG)
        assert emu.trips() == []
    finally:
        emu.stop(HANG)
    calrig = load_calibration_rig(rig)
    record = load_calibration(rig.parent / "calibration" / "L4.yaml")
    err = abs(record.youngs_modulus / true_modulus("L4") - 1.0) * 39639.0
    assert err < calrig.procedure.zero_return_tolerance, record.youngs_modulus
    (run,) = [p for p in (tmp_path / "rec").iterdir() if p.is_dir()]
    assert (run / "run.mcap").is_file() and (run / "report.md").is_file()
