"""CANopen on a real SocketCAN vcan0: the two CiA 404-style nodes of rigs/amp-canopen.yaml served
by canopen's LocalNode in a separate process (``python -m rigdaq.sim.canopen_node``), rigdaq
reading their TPDO mapping by SDO, starting them by NMT, producing the SYNC and decoding their
synchronous TPDOs; stopped by NMT at the end.

At 2 Hz (the node process answers a SYNC in 60-80 ms of the emulated VM's CPU per node), with
the heartbeat timeout widened to 5 s for its slow CPU; about 7 s of SYNCs after the imports.
"""

from __future__ import annotations

import pytest

from ..canopen_rig import served_in_another_process

pytestmark = pytest.mark.timeout(1200)


@pytest.mark.socketcan
def test_canopen_nodes_in_another_process_on_vcan0(vcan_channel, tmp_path) -> None:
    served_in_another_process(tmp_path, "socketcan", vcan_channel, hang=600.0)
