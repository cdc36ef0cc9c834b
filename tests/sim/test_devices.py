"""Plant, hangers, 6clc and amplifier: closed forms, thesis numbers, frames vs cantools."""

from __future__ import annotations

from pathlib import Path

import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.analysis.epls import ElasticLinear, ElasticNonlinear
from rigdaq.analysis.suspension import six_component_loads
from rigdaq.config.truth import BridgeTruth, SuspensionTruth
from rigdaq.loadcell.bridge import strain_from_ratio
from rigdaq.loadcell.sixaxis import SixAxisGeometry
from rigdaq.sim.amplifier import BridgeAmplifier
from rigdaq.sim.hangers import hanger_loads
from rigdaq.sim.plant import MULTILEAF, PARABOLIC, LeafSpringPlant, spring_model
from rigdaq.sim.sixclc import SixClcSim

DBC = Path(__file__).resolve().parents[2] / "rigs" / "rigdaq.dbc"


def test_multileaf_spring_near_minus_50_kn_at_minus_32_mm(truth):
    assert truth.spring == MULTILEAF
    assert LeafSpringPlant(MULTILEAF).step(-0.032) == pytest.approx(-50e3, rel=0.01)
    assert isinstance(spring_model(MULTILEAF), ElasticNonlinear)
    assert isinstance(spring_model(PARABOLIC), ElasticLinear)


def test_plant_stepping_equals_the_model_on_the_whole_history():
    t = np.linspace(0, 8, 2001)
    x = -0.016 - 0.016 * np.sin(2 * np.pi * 0.25 * t)
    plant = LeafSpringPlant(MULTILEAF)
    stepped = np.concatenate([plant.advance(x[:700]), [plant.step(v) for v in x[700:]]])
    assert stepped == pytest.approx(spring_model(MULTILEAF).force(x), abs=1e-9)
    # a hysteresis loop: unloading force below loading force at the same displacement
    assert np.ptp(stepped) > 40e3


def test_hanger_split_eq_4_1_to_4_6():
    s = SuspensionTruth(lf=0.51, lr=0.478)
    fs = np.array([-50e3, -25e3, 0.0])
    z = np.array([-0.032, -0.016, 0.0])
    h = hanger_loads(fs, z, s)
    assert h.front[:, 2] + h.rear[:, 2] == pytest.approx(-fs)  # Eq 4.1 + 4.2
    assert h.front[:, 2] == pytest.approx(-0.478 * fs / 0.988)
    assert h.front[:, 0] == pytest.approx(h.front[:, 2] / np.tan(np.radians(70.7 - 337.5 * z)))
    assert h.rear[:, 0] == pytest.approx(-h.rear[:, 2] / np.tan(np.radians(71.6 - 298 * z)))
    assert np.all(h.front[:, 1] == 0) and np.all(h.rear[:, 1] == 0)
    vertical = hanger_loads(fs, z, SuspensionTruth(0.51, 0.478, longitudinal=False))
    assert np.all(vertical.front[:, 0] == 0) and np.all(vertical.rear[:, 0] == 0)


def test_sixclc_cells_and_loads_are_eq_a6_and_a4(truth):
    sim = SixClcSim(truth.front, truth.bridge, np.random.default_rng(1))
    h = hanger_loads([-50e3, -10e3], [-0.032, -0.006], truth.suspension)
    r = sim.read(h.front)
    g = SixAxisGeometry.symmetric(0.045, 0.035, 0.0825)
    b = g.applied_loads(h.front, truth.front.point)
    assert g.matrix @ r.cell_forces[0] == pytest.approx(b[0])
    assert r.loads == pytest.approx(
        six_component_loads(h.front[:, 0], h.front[:, 2], truth.front.point), abs=1e-6
    )
    # strain from each cell's TRUE modulus and area; ratio from the full Poisson bridge
    clean = sim.clean_ratios(r.cell_forces) - sim.zero_offset
    eps = strain_from_ratio(clean, 2.1, 0.3)
    ea = np.array([c.youngs_modulus * c.area for c in truth.front.cells])
    assert eps * ea == pytest.approx(r.cell_forces, rel=1e-12)


def test_bridge_noise_and_overload(truth):
    bridge = BridgeTruth(noise=2e-7, overload=1e-3)
    sim = SixClcSim(truth.front, bridge, np.random.default_rng(2))
    r = sim.read(np.zeros((20000, 3)))
    dev = r.ratios - sim.zero_offset
    assert dev.std(axis=0) == pytest.approx(2e-7, rel=0.05)
    assert not r.overload.any()
    big = sim.read([[0.0, 0.0, 1.2e5]])
    assert big.overload[0, 3]  # Z1 carries most of a vertical load


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-8.3e-3, 8.3e-3), min_size=6, max_size=6), st.integers(0, 100000))
def test_amplifier_frames_decode_with_cantools(ratios, counter):
    db = cantools.database.load_file(str(DBC))
    amp = BridgeAmplifier(DBC, ("BRIDGE_R1", "BRIDGE_R2", "BRIDGE_R3"))
    (frames,) = amp.frames([counter], [ratios])
    got = []
    for msg, name in zip(frames, ("BRIDGE_R1", "BRIDGE_R2", "BRIDGE_R3"), strict=True):
        assert msg.arbitration_id == db.get_message_by_name(name).frame_id and msg.dlc == 8
        d = db.decode_message(msg.arbitration_id, msg.data)
        assert d["counter"] == counter % 4096
        assert d["overload_a"] == d["fault_a"] == 0
        got += [d["ch_a"], d["ch_b"]]
    assert got == pytest.approx(ratios, abs=0.5e-9 + 1e-15)


def test_amplifier_saturates_with_overload_bit():
    db = cantools.database.load_file(str(DBC))
    amp = BridgeAmplifier(DBC, ("BRIDGE_F1", "BRIDGE_F2", "BRIDGE_F3"))
    (frames,) = amp.frames([5], [[0.02, 0, 0, 0, 0, -0.02]], fault=[[0, 0, 0, 1, 0, 0]])
    d1 = db.decode_message(frames[0].arbitration_id, frames[0].data)
    d2 = db.decode_message(frames[1].arbitration_id, frames[1].data)
    d3 = db.decode_message(frames[2].arbitration_id, frames[2].data)
    assert d1["overload_a"] == 1 and d1["ch_a"] == pytest.approx(0.008388607)
    assert d3["overload_b"] == 1 and d3["ch_b"] == pytest.approx(-0.008388608)
    assert d2["fault_b"] == 1 and d2["overload_b"] == 0
