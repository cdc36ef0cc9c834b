"""The CANopen example rig (rigs/amp-canopen.yaml) on the stepped virtual rig: two CiA 404-style
nodes served with canopen's LocalNode reproduce the simulation's cells, a node missing SYNCs is
counted lost, and an EMCY or a lost heartbeat stops a run naming the node."""

from __future__ import annotations

import numpy as np
import pytest

from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.record.hdf5_read import read_run_file
from rigdaq.record.process import process_run
from rigdaq.sequence.runner import Runner
from rigdaq.sim.canopen_node import CanopenAmplifiers, NodeFault
from rigdaq.sim.drivers import SteppedDriver
from rigdaq.sim.loopback import SimLoop

from ..canopen_rig import FAST_HEARTBEAT, RIG, write_rig
from .test_acquisition import REST, cell_sigma, converted, drive_sine


def test_canopen_rig_reproduces_the_cells(truth, channel) -> None:
    rig = load_rig(RIG)
    with SimLoop(rig, channel=channel) as loop:
        twin = loop.rig.amplifiers
        assert isinstance(twin, CanopenAmplifiers)
        assert {n.state for n in twin.nodes.values()} == {"OPERATIONAL"}
        drive_sine(loop)
        s, c = converted(loop)
        t = loop.all_truth()
        h = loop.acquisition.health.snapshot()
    assert {n.state for n in twin.nodes.values()} == {"PRE-OPERATIONAL"}  # NMT at stop
    assert s.complete.all() and np.array_equal(s.sample, t.sample)
    assert h["frames_lost"] == 0 and h["rejected_frames"] == {} and h["unknown_ids"] == {}
    assert h["messages"]["SYNC"] == len(t) and h["messages"]["AMP2_TPDO3"] == len(t)
    assert h["canopen"]["AMP1"]["heartbeats"] > 0 and not h["canopen"]["AMP1"]["fault"]
    # the ratios as sent: INTEGER32 in 1e-6 mV/V, i.e. 1e-9 V/V a digit
    ratios = np.hstack([t.front_cells.ratios, t.rear_cells.ratios])[s.sample]
    got = np.column_stack([s.values[cell] for cell in rig.cells]) * 1e-3
    assert np.abs(got - ratios).max() <= 0.5e-9 + 1e-15
    noise = truth.bridge.noise
    sigma = cell_sigma(rig, truth, noise)
    true_cells = np.hstack([t.front_cells.cell_forces, t.rear_cells.cell_forces])
    err = c.force - true_cells[s.sample]
    assert np.all(np.abs(err) < 6 * sigma + 6 * sigma / np.sqrt(REST - 20))


def test_a_node_missing_syncs_is_counted_lost(channel) -> None:
    with SimLoop(load_rig(RIG), channel=channel) as loop:
        loop.rig.amplifiers.inject(NodeFault("AMP2", 150, "sync", count=5))
        loop.hold(300)
        s = loop.collect()
        h = loop.acquisition.health.snapshot()
    gap = (s.sample >= 150) & (s.sample < 155)
    assert np.isnan(s.values["L13"][gap]).all() and not np.isnan(s.values["L13"][~gap]).any()
    assert not np.isnan(s.values["L1"]).any()
    assert h["missing_frames"] == {f"rig/AMP2_TPDO{k}": 5 for k in (1, 2, 3)}
    assert h["lost_by_cause"]["counter_gap"] == 15 and h["samples_incomplete"] == 5


SEQUENCE = "rigdaq: sequence/1\nname: short\nsteps:\n  - tare: {duration: 0.5 s}\n"


@pytest.mark.parametrize(
    ("fault", "why"),
    [
        (NodeFault("AMP2", 600, "emcy", code=0x5000), "CANopen node AMP2: EMCY 0x5000"),
        (NodeFault("AMP1", 600, "heartbeat"), "CANopen node AMP1: heartbeat lost: none for"),
    ],
)
def test_a_node_fault_stops_the_run_named(tmp_path, channel, fault, why) -> None:
    rig = write_rig(tmp_path, **FAST_HEARTBEAT)
    seq = tmp_path / "seq.yaml"
    seq.write_text(SEQUENCE + "  - dwell: {duration: 20 s}\n")
    driver = SteppedDriver(rig, channel=channel)
    try:
        driver.sim.amplifiers.inject(fault)
        result = Runner(rig, load_sequence(seq), driver, root=tmp_path / "rec").run()
    finally:
        driver.close()
    assert result.status == "abort"
    assert f"CANopen node {fault.node} (stop)" in result.reason and why in result.reason
    assert result.link_health["canopen"][fault.node]["fault"] in result.reason
    assert any(b["limit"] == f"CANopen node {fault.node}" for b in result.breaches)
    assert result.samples < 20 * 500


def test_a_canopen_run_is_processed_again_from_its_recording(tmp_path, channel) -> None:
    rig = load_rig(RIG)
    seq = tmp_path / "seq.yaml"
    seq.write_text(SEQUENCE + "  - dwell: {duration: 1 s}\n")
    driver = SteppedDriver(rig, channel=channel)
    try:
        result = Runner(rig, load_sequence(seq), driver, root=tmp_path / "rec").run()
    finally:
        driver.close()
    assert result.status == "success", result.reason
    assert result.link_health["canopen"]["AMP2"]["state"] == "OPERATIONAL"
    # the EDS travels in the recording: the rig is rebuilt from it, the TPDOs decoded again
    res = process_run(result.run.path)
    live, again = read_run_file(result.run.hdf5), read_run_file(res.path)
    assert set(live) == set(again) and res.rows == live["time"].shape[0] > 700
    assert np.isfinite(live["cells/L13/force"]).all()
    assert [k for k in live if not _equal(live[k], again[k])] == []


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    if a.dtype.names:
        return all(_equal(a[k], b[k]) for k in a.dtype.names)
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
