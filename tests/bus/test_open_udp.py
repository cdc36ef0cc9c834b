"""``udp_multicast`` buses of two groups on one host do not hear each other (IP_MULTICAST_ALL)."""

from __future__ import annotations

import os
import sys
import time

import can
import pytest

from rigdaq.bus.open import open_bus
from rigdaq.config.can import BusConfig


def _cfg(group: str) -> BusConfig:
    return BusConfig("rig", "udp_multicast", group, 1_000_000, False, "unused.dbc")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="IP_MULTICAST_ALL is Linux's")
def test_a_udp_bus_hears_its_own_group_only() -> None:
    base = f"239.77.{os.getpid() % 250 + 1}"
    with (
        open_bus(_cfg(f"{base}.1")) as mine,
        open_bus(_cfg(f"{base}.2")) as other,
        open_bus(_cfg(f"{base}.1")) as peer,
    ):
        other.send(can.Message(arbitration_id=0x222, is_extended_id=False, data=b"\x02"))
        peer.send(can.Message(arbitration_id=0x111, is_extended_id=False, data=b"\x01"))
        got = []
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            msg = mine.recv(0.1)
            if msg is not None:
                got.append(msg.arbitration_id)
        assert got == [0x111]  # the other group's 0x222 never arrives
