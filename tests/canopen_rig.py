"""Shared by the CANopen tests: rigs/amp-canopen.yaml written elsewhere with some keys changed."""

from __future__ import annotations

from pathlib import Path

from rigdaq.config import load_rig
from rigdaq.config.rig import Rig

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "rigs" / "amp-canopen.yaml"
EDS = ROOT / "rigs" / "amp404.eds"
#: the heartbeat of both nodes at 50 ms, lost after 0.3 s (a short wait for a test)
FAST_HEARTBEAT = {
    "heartbeat: 100 ms, heartbeat_timeout: 1 s}\n": "heartbeat: 50 ms, heartbeat_timeout: 0.3 s}\n"
}


def rig_text(**replace: str) -> str:
    """rigs/amp-canopen.yaml with absolute paths and each ``old -> new`` of ``replace``."""
    text = RIG.read_text()
    for old, new in {
        "simulation: sim/": f"simulation: {ROOT}/rigs/sim/",
        "calibration_dir: ../calibration": f"calibration_dir: {ROOT}/calibration",
        "dbc: amp-canopen.dbc": f"dbc: {ROOT}/rigs/amp-canopen.dbc",
        "eds: amp404.eds": f"eds: {ROOT}/rigs/amp404.eds",
        **replace,
    }.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def write_rig(base: Path, **replace: str) -> Rig:
    """:func:`rig_text` written to ``base/rig.yaml`` and loaded."""
    path = base / "rig.yaml"
    path.write_text(rig_text(**replace))
    return load_rig(path)
