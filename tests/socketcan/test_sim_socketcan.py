"""Contract test: the same acquisition checks of the virtual rig on ``virtual`` and on vcan0.

Kept small (a few hundred samples) because the socketcan run happens inside an emulated VM
(scripts/vcan-run) that is 50-75x slower than the host; no timing assertions.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pytest

from rigdaq.config.rig import load_rig
from rigdaq.sim.faults import BusOff, CorruptDlc, DropFrames, ErrorBurst, Stall, UnknownIds
from rigdaq.sim.loopback import SimLoop

RIG_FILE = Path(__file__).resolve().parents[2] / "rigs" / "multileaf-spring-only.yaml"
REST, N = 60, 300
FAULTS = [
    DropFrames("BRIDGE_F2", start=100, count=2),
    CorruptDlc("BRIDGE_R1", sample=110),
    UnknownIds(sample=120, arbitration_id=0x7E0, count=3),
    ErrorBurst(sample=130, count=4),
    Stall(start=150, samples=5),
    BusOff(sample=200),
]
_ids = itertools.count()


@pytest.fixture(
    params=["virtual", pytest.param("socketcan", marks=pytest.mark.socketcan)],
)
def bus_channel(request: pytest.FixtureRequest) -> tuple[str, str]:
    if request.param == "socketcan":
        return "socketcan", request.getfixturevalue("vcan_channel")
    return "virtual", f"contract-{next(_ids)}"


def _wait(predicate, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError("condition not reached")
        time.sleep(0.01)


def test_virtual_rig_acquisition_contract(bus_channel):
    interface, channel = bus_channel
    rig = load_rig(RIG_FILE)
    with SimLoop(rig, interface=interface, channel=channel, faults=FAULTS, every=10) as loop:
        h = loop.acquisition.health
        bus = h.bus(loop.bus_name)
        loop.hold(REST)
        loop.drive(np.linspace(0.0, -0.03, 14))  # to sample 200, the bus-off
        loop.step(1)
        _wait(lambda: bus.reopen_count == 1)
        loop.drive([-0.03] * 9)
        loop.step(N - 291)
        s = loop.collect(timeout=120.0)
        t = loop.all_truth()
        log = loop.rig.fault_log
    assert len(t) == N
    # link health: exactly what was injected
    assert h.missing_frames == {
        "rig/BRIDGE_F2": 2 + 5,
        "rig/BRIDGE_R1": 1 + 5,
        **{
            f"rig/{m}": 5
            for m in ("ACTUATOR_FB", "BRIDGE_F1", "BRIDGE_F3", "BRIDGE_R2", "BRIDGE_R3")
        },
    }
    assert h.wrong_dlc == log.wrong_dlc == {"BRIDGE_R1": 1}
    assert h.unknown_ids == log.unknown_ids == {0x7E0: 3}
    assert bus.error_frames == log.error_frames == 5
    assert bus.error_classes == {"protocol": 4, "bus_off": 1}
    assert bus.bus_off_events == 1 and bus.stopped is None
    assert h.samples_lost == 5 and len(s) == N - 5
    assert h.samples_complete == N - 5 - 3 and h.samples_incomplete == 3
    assert bus.buffer_full == 0
    # values: the acquisition reproduces the simulation's own loads within the bridge noise
    rest = s.complete & (s.sample < REST - 10)
    loop.converter.tare({k: v[rest] for k, v in s.values.items()})
    c = loop.converter.convert(s)
    ok = s.complete
    i = s.sample[ok]
    true_cells = np.hstack([t.front_cells.cell_forces, t.rear_cells.cell_forces])[i]
    assert np.abs(c.force[ok] - true_cells).max() < 40.0  # about 3 N rms per cell
    assert np.abs(c.loads["front"][ok, 2] - t.front[i, 2]).max() < 60.0
    assert np.abs(c.loads["rear"][ok, 2] - t.rear[i, 2]).max() < 60.0
    assert t.spring_force.min() < -40e3
    assert not t.tripped.any()
