"""Acquiring the virtual rig reproduces its own truth: cells, six-component and hanger loads."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigdaq.loadcell.bridge import strain_from_ratio
from rigdaq.loadcell.uniaxial import fit_youngs_modulus
from rigdaq.sim.loopback import SimLoop

REST = 200  # samples at rest before driving: the tare


def drive_sine(loop: SimLoop, cycles: float = 1.0, points: int = 100) -> None:
    loop.hold(REST)
    phase = np.linspace(0, 2 * np.pi * cycles, points)
    loop.drive(-0.016 + 0.016 * np.cos(phase) - 0.016)


def converted(loop: SimLoop):
    s = loop.collect()
    rest = s.sample < REST - 20
    loop.converter.tare({k: v[rest] for k, v in s.values.items()})
    return s, loop.converter.convert(s)


def cell_sigma(rig, truth, noise: float) -> np.ndarray:
    """rms cell-force noise [N] from the bridge noise: dF = 2 dr E A / (GF (1 + nu))."""
    ea = np.array([rig.calibrations[c].stiffness for c in rig.cells])
    return noise * 2.0 / (truth.bridge.gauge_factor * (1 + truth.bridge.poisson)) * ea


def test_reproduces_cells_loads_and_hangers_within_bridge_noise(rig, truth, channel):
    with SimLoop(rig, channel=channel) as loop:
        drive_sine(loop)
        s, c = converted(loop)
        t = loop.all_truth()
        h = loop.acquisition.health
    assert s.complete.all() and len(s) == len(t) and h.frames_lost == 0
    i = s.sample
    assert np.array_equal(i, t.sample)
    assert t.spring_force.min() < -40e3  # the sine really loaded the spring
    sigma = cell_sigma(rig, truth, truth.bridge.noise)
    true_cells = np.hstack([t.front_cells.cell_forces, t.rear_cells.cell_forces])
    err = c.force - true_cells[i]
    tare_err = sigma / np.sqrt(REST - 20)
    assert np.all(np.abs(err) < 6 * sigma + 6 * tare_err)
    assert np.sqrt((err**2).mean(axis=0)) == pytest.approx(sigma, rel=0.15)
    for name, true_loads in (("front", t.front_cells.loads), ("rear", t.rear_cells.loads)):
        a = rig.loadcell(name).geometry.matrix
        idx = [rig.cells.index(x) for x in rig.loadcell(name).cells]
        load_sigma = np.sqrt((a**2) @ (sigma[idx] ** 2 + tare_err[idx] ** 2))
        lerr = c.loads[name] - true_loads[i]
        assert np.all(np.abs(lerr) < 6 * load_sigma)
        assert np.all(np.sqrt((lerr**2).mean(axis=0)) <= 1.2 * load_sigma)
        # hanger forces are the applied force of Eq A.8: FAx = Fx, FAz = Fz
        hanger = getattr(t, name)[i]
        assert np.abs(c.loads[name][:, 0] - hanger[:, 0]).max() < 6 * load_sigma[0]
        assert np.abs(c.loads[name][:, 2] - hanger[:, 2]).max() < 6 * load_sigma[2]
    a = truth.actuator
    assert np.abs(c.displacement - t.displacement).max() < 6 * a.displacement_noise + 1e-6
    assert np.std(c.actuator_force - t.spring_force) == pytest.approx(a.force_noise, rel=0.15)


def test_a_wrong_calibration_is_discovered(rig, truth, channel):
    """The truth, not calibration/, sets the cells: a cell whose true modulus differs from its
    record reads wrong, and fitting E against the true force recovers the true modulus."""
    cells = dict(truth.cells)
    true_e = 0.95 * cells["L4"].youngs_modulus
    cells["L4"] = dataclasses.replace(cells["L4"], youngs_modulus=true_e)
    front = dataclasses.replace(truth.front, cells=tuple(cells[c.name] for c in truth.front.cells))
    wrong = dataclasses.replace(truth, cells=cells, front=front)
    with SimLoop(rig, channel=channel, truth=wrong) as loop:
        drive_sine(loop)
        s, c = converted(loop)
        t = loop.all_truth()
    k = rig.cells.index("L4")
    true_force = t.front_cells.cell_forces[s.sample, 3]
    loaded = np.abs(true_force) > 5e3
    gain = c.force[loaded, k] / true_force[loaded]
    assert np.median(gain) == pytest.approx(
        rig.calibrations["L4"].youngs_modulus / true_e, rel=2e-3
    )
    strain = strain_from_ratio(c.ratio[:, k] - c.ratio[: REST - 20, k].mean(), 2.1, 0.3)
    fit = fit_youngs_modulus(strain, true_force, rig.calibrations["L4"].area, method="lstsq")
    assert fit.youngs_modulus == pytest.approx(true_e, rel=1e-3)
