"""A ``candump -l`` log written by can-utils on vcan0 imports into the same run as the same
frames written by python-can's BLF writer (the host suite proves BLF imports equal the original).
"""

from __future__ import annotations

from pathlib import Path

import can
import h5py
import numpy as np

from rigdaq.canmodel.frames import Frames
from rigdaq.config import load_rig
from rigdaq.interchange.importer import import_log
from rigdaq.record.synthetic import SyntheticFrames

from .test_vcan_interop import candump_capture

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
SAMPLES = 300  # 2,100 frames: the VM sends them within the 4.1 s the aligner tolerates


def series(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path) as f:
        f.visititems(
            lambda n, o: (
                out.__setitem__(n, o[()])
                if isinstance(o, h5py.Dataset) and o.dtype.kind in "iuf"
                else None
            )
        )
    return out


def test_candump_log_imports_like_the_same_frames_in_blf(
    vcan_bus, can_utils, vcan_channel, tmp_path
):
    rig = load_rig(RIG)
    frames = Frames.concatenate(rx for rx, _ in SyntheticFrames(rig.can).blocks(SAMPLES, 50))
    sent = frames.to_messages(channel=vcan_channel)
    out = candump_capture(can_utils["candump"], vcan_bus, vcan_channel, sent, "-l", cwd=tmp_path)
    (log,) = tmp_path.glob("candump-*.log")
    assert len(log.read_text().splitlines()) == len(sent), out

    blf = tmp_path / "same.blf"
    with can.Logger(blf) as writer:
        for msg in sent:
            writer.on_message_received(msg)
    from_candump = import_log(log, rig, tmp_path / "a").processed
    from_blf = import_log(blf, rig, tmp_path / "b").processed
    assert from_candump.rows == from_blf.rows > SAMPLES - 10
    assert from_candump.link_health == from_blf.link_health
    a, b = series(from_candump.path), series(from_blf.path)
    assert sorted(a) == sorted(b)
    for name in b:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
