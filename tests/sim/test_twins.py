"""The example amplifier rigs on the virtual bus: a counter-less 4 x int16 big-endian amplifier
placed by timestamp, and float32 strain amplifiers released by SYNC, each reproducing the
simulation's cell forces as the default BRIDGE frames do."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigdaq.config import load_rig
from rigdaq.sim.loopback import SimLoop
from rigdaq.sim.twins import amplifier_twin

from .test_acquisition import REST, cell_sigma, converted, drive_sine

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("name", "resolution"),
    [
        ("amp4-time", 0.2e-6 / np.sqrt(12)),  # 0.2 uV/V digits: rms quantisation
        ("ampf-sync", 0.0),  # float32 strain in ue: no quantisation to speak of
    ],
)
def test_example_amplifier_rig_reproduces_cell_forces(name, resolution, truth, channel) -> None:
    rig = load_rig(ROOT / "rigs" / f"{name}.yaml")
    assert amplifier_twin(rig) is not None
    with SimLoop(rig, channel=channel) as loop:
        drive_sine(loop)
        s, c = converted(loop)
        t = loop.all_truth()
        h = loop.acquisition.health.snapshot()
    assert s.complete.all() and np.array_equal(s.sample, t.sample)
    assert h["frames_lost"] == 0 and h["rejected_frames"] == {} and h["unknown_ids"] == {}
    assert t.spring_force.min() < -40e3
    noise = np.sqrt(truth.bridge.noise**2 + resolution**2)
    sigma = cell_sigma(rig, truth, noise)
    true_cells = np.hstack([t.front_cells.cell_forces, t.rear_cells.cell_forces])
    err = c.force - true_cells[s.sample]
    tare_err = sigma / np.sqrt(REST - 20)
    assert np.all(np.abs(err) < 6 * sigma + 6 * tare_err)
    assert np.sqrt((err**2).mean(axis=0)) == pytest.approx(sigma, rel=0.15)
    if name == "ampf-sync":
        assert h["messages"]["SYNC"] == len(t) and np.isnan(c.ratio).all()
    else:
        assert abs(h["clock_drift_ppm"]["rig/AMP4_1"]) < 1.0
