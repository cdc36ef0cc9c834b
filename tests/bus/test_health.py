"""Error-frame decoding and the link-health snapshot."""

from __future__ import annotations

import json

from rigdaq.bus.health import LinkHealth, decode_error_frame


def test_error_classes_and_controller_status() -> None:
    classes, status = decode_error_frame(0x004, bytes([0, 0x01 | 0x10, 0, 0, 0, 0, 0, 0]))
    assert classes == ["controller"] and status == ["rx_overflow", "rx_passive"]
    assert decode_error_frame(0x040, b"") == (["bus_off"], [])
    assert decode_error_frame(0x3FF, bytes(8))[0][-1] == "counters"
    assert decode_error_frame(0x008, bytes([0, 0x01]))[1] == []  # data[1] only for CRTL


def test_snapshot_is_json_and_counts() -> None:
    h = LinkHealth(("rig",))
    assert h.count_error_frame("rig", 0x040, bytes(8))
    assert not h.count_error_frame("rig", 0x004, bytes([0, 1]))
    h.count("unknown_ids", 0x7FF, 3)
    h.count("missing_frames", "rig/BRIDGE_F1", 2)
    h.bus("rig").buffer_full = 5
    snap = json.loads(json.dumps(h.snapshot()))
    rig = snap["buses"]["rig"]
    assert rig["error_frames"] == 2 and rig["bus_off_events"] == 1
    assert rig["error_classes"] == {"bus_off": 1, "controller": 1}
    assert rig["controller_status"] == {"rx_overflow": 1}
    assert snap["unknown_ids"] == {"0x7FF": 3}
    assert snap["frames_lost"] == 7
