"""The float32 amplifier released by SYNC (rigs/ampf-sync.yaml) on a real SocketCAN vcan0.

The sync framing numbers samples by the order of frames on the bus, so it holds on any bus;
kept small because the socketcan run happens inside an emulated VM. (The time framing needs
timestamps on the sample clock, which a stepped rig on vcan0 does not give: its frames arrive
at the machine's pace.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigdaq.config.rig import load_rig
from rigdaq.sim.loopback import SimLoop

RIG_FILE = Path(__file__).resolve().parents[2] / "rigs" / "ampf-sync.yaml"


@pytest.mark.socketcan
def test_sync_released_float_amplifier_on_vcan0(vcan_channel) -> None:
    rig = load_rig(RIG_FILE)
    with SimLoop(rig, interface="socketcan", channel=vcan_channel, every=10) as loop:
        loop.hold(60)
        loop.drive(np.linspace(0.0, -0.03, 10))
        s = loop.collect(timeout=120.0)
        t = loop.all_truth()
        h = loop.acquisition.health.snapshot()
    assert len(s) == len(t) and s.complete.all() and np.array_equal(s.sample, t.sample)
    assert h["frames_lost"] == 0 and h["messages"]["SYNC"] == len(t)
    rest = s.sample < 50
    loop.converter.tare({k: v[rest] for k, v in s.values.items()})
    c = loop.converter.convert(s)
    true_cells = np.hstack([t.front_cells.cell_forces, t.rear_cells.cell_forces])[s.sample]
    assert np.abs(c.force - true_cells).max() < 40.0  # about 3 N rms per cell
