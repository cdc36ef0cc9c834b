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
    h.bus("rig").kernel_drops = 4
    snap = json.loads(json.dumps(h.snapshot()))
    rig = snap["buses"]["rig"]
    assert rig["error_frames"] == 2 and rig["bus_off_events"] == 1
    assert rig["error_classes"] == {"bus_off": 1, "controller": 1}
    assert rig["controller_status"] == {"rx_overflow": 1}
    assert snap["unknown_ids"] == {"0x7FF": 3}
    # the 2 frames of the counter gap are within the 4 kernel drops: 5 + 4 lost, not 11
    assert snap["lost_by_cause"] == {"counter_gap": 0, "ring_full": 5, "kernel_drop": 4}
    assert snap["frames_lost"] == 9


def test_each_lost_frame_counted_once_with_its_cause() -> None:
    h = LinkHealth(("rig",))
    h.add_source("rig/A", "rig", 0x101, False)
    h.add_source("rig/A[m=1]", "rig", 0x102, False)
    h.add_source("rig/A[m=2]", "rig", 0x102, False)  # two signal sets of one id
    for _ in range(3):
        h.count_ring_drop("rig", 0x101, False)
    h.count_ring_drop("rig", 0x102, False)
    h.count_ring_drop("rig", 0x7FF, False)  # not an aligned message: no gap to explain
    h.count("missing_frames", "rig/A", 5)  # 3 explained by the ring, 2 by nothing
    h.count("missing_frames", "rig/A[m=1]", 1)
    h.count("missing_frames", "rig/A[m=2]", 1)  # 1 of the 2 explained by the ring
    assert h.lost_by_cause == {"counter_gap": 3, "ring_full": 5, "kernel_drop": 0}
    h.bus("rig").kernel_drops = 2
    assert h.lost_by_cause == {"counter_gap": 1, "ring_full": 5, "kernel_drop": 2}
    assert h.frames_lost == 8
    assert h.snapshot()["buses"]["rig"]["ring_dropped"] == {"0x101": 3, "0x102": 1, "0x7FF": 1}
