"""Helpers of the hardware-path calibration tests: ``rigdaq emulate rigs/calibration.yaml`` in
one process and ``rigdaq calibrate`` (no ``--virtual``) in another (``udp_multicast`` on the
host: tests/calibrate/test_hardware.py; vcan0 in the VM: tests/socketcan/test_calibrate_vcan.py).

The calibration runs in real time, so the test rig file keeps the procedure and shortens what the
rig file lets a lab choose: one check cycle (``procedure.check_cycles``), a short calibration
history (``procedure.history``: -39,639 N to +19,819.6 N with 1 s dwells, about 11 s instead of
3 minutes) and a virgin cell whose residual offset is within the zero-return tolerance, so no
shakedown is needed; its sample rate is lower, and the simulated actuator's watchdogs are
``watchdog_scale`` times the real ones (a loaded test machine, a slow VM)."""

from __future__ import annotations

import itertools
import shutil
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
_ids = itertools.count()

HISTORY = {
    "version": 1,
    "sample_rate": 50.0,
    "signals": {
        "calibration": {
            "kind": "history",
            "quantity": "force",
            "description": "short calibration history for real-time tests, 1 s dwells",
            "rate": 20000.0,
            "levels": [
                [0.0, 1.0],
                [-19819.5, 1.0],
                [-39639.0, 1.0],
                [-19819.5, 1.0],
                [0.0, 1.0],
                [19819.6, 1.0],
                [0.0, 1.5],
            ],
        }
    },
}


def calrig_file(
    tmp: Path, interface: str, channel: str, rate: float = 50.0, watchdog_scale: float = 1.0
) -> Path:
    """A copy of rigs/calibration.yaml on ``interface`` / ``channel`` at ``rate`` [Hz], beside a
    private copy of calibration/ (see the module docstring); returns its path."""
    d = tmp / f"calrig-{next(_ids)}"
    (d / "sim").mkdir(parents=True)
    shutil.copytree(ROOT / "calibration", d / "calibration")
    rig = yaml.safe_load((ROOT / "rigs" / "calibration.yaml").read_text())
    rig["calibration_dir"] = "calibration"
    rig["simulation"] = "sim/calibration.sim.yaml"
    rig["procedure"]["check_cycles"] = 1
    rig["procedure"]["history"] = "history.yaml"
    rig["can"]["sample_rate"] = f"{rate:g} Hz"
    rig["can"]["setpoint"]["rate"] = f"{rate:g} Hz"
    for bus in rig["can"]["buses"].values():
        bus.update(interface=interface, channel=channel)
        bus["dbc"] = str(ROOT / "rigs" / bus["dbc"])
    sim = yaml.safe_load((ROOT / "rigs" / "sim" / "calibration.sim.yaml").read_text())
    sim["residual_offset"]["initial"] = 2.0  # within the 5 N tolerance: no shakedown
    sim["actuator"]["heartbeat_timeout"] = f"{50 * watchdog_scale:g} ms"
    sim["actuator"]["counter_timeout"] = f"{100 * watchdog_scale:g} ms"
    (d / "sim" / "calibration.sim.yaml").write_text(yaml.safe_dump(sim, sort_keys=False))
    (d / "history.yaml").write_text(yaml.safe_dump(HISTORY, sort_keys=False))
    path = d / "calibration.yaml"
    path.write_text(yaml.safe_dump(rig, sort_keys=False))
    return path


def true_modulus(cell: str) -> float:
    """The emulated cell's true E [Pa] (rigs/sim/calibration.sim.yaml)."""
    sim = yaml.safe_load((ROOT / "rigs" / "sim" / "calibration.sim.yaml").read_text())
    return float(sim["cells"][cell]["youngs_modulus"])
