"""MDF4 bus logging of CAN FD: 64 data bytes, DLC codes, EDL/BRS, classic frames on the same FD
bus; written by ``export_mdf`` and read back by rigdaq's MF4 log reader and python-can's."""

from __future__ import annotations

from pathlib import Path

import can
import h5py
import numpy as np

from rigdaq.canmodel.frames import FLAG_BRS, FLAG_FD, Frames
from rigdaq.interchange.logs import read_log
from rigdaq.interchange.mdf import FD_LENGTHS, export_mdf
from rigdaq.record.mcap_writer import FrameRecorder

T0 = 1_765_674_123_000_000_000
RIG_YAML = "can:\n  buses:\n    fdbus: {fd: true}\n"


def fd_and_classic() -> tuple[Frames, Frames]:
    rng = np.random.default_rng(3)
    n = 40
    dlc = rng.choice(FD_LENGTHS, n).astype(np.uint8)
    data = rng.integers(0, 256, (n, 64)).astype(np.uint8)
    data[np.arange(64)[None, :] >= dlc[:, None]] = 0
    t = T0 + np.arange(n, dtype=np.int64) * 1_000_000
    ids = rng.integers(0, 0x800, n).astype(np.uint32)
    fd = Frames(t, ids, np.full(n, FLAG_FD | FLAG_BRS, np.uint8), dlc, data)
    classic_data = rng.integers(0, 256, (n, 8)).astype(np.uint8)
    classic = Frames(
        t + 500_000, np.full(n, 0x123, np.uint32), np.zeros(n, np.uint8), np.full(n, 8, np.uint8),
        classic_data,
    )  # fmt: skip
    return fd, classic


def test_fd_bus_logging_round_trip(tmp_path: Path) -> None:
    fd, classic = fd_and_classic()
    mcap = tmp_path / "run.mcap"
    with FrameRecorder(mcap, buses=("fdbus",), metadata={"rig": {"yaml": RIG_YAML}}) as rec:
        rec.put_frames("fdbus", classic)  # the group's first block is classic: widened to 64
        rec.put_frames("fdbus", fd)
    h5 = tmp_path / "run.h5"
    with h5py.File(h5, "x") as f:
        f.create_dataset("time", data=np.arange(3) / 500.0).attrs["start_arrival_ns"] = T0
    out, n, rows = export_mdf(mcap, h5, tmp_path / "run.mf4")
    assert (n, rows) == (80, 3)

    (block,) = list(read_log(out))
    back = block.frames
    expected = Frames.concatenate([classic, fd])
    for field in ("t_ns", "id", "flags", "dlc", "data"):
        np.testing.assert_array_equal(getattr(back, field), getattr(expected, field))

    with can.LogReader(out) as reader:
        msgs = sorted(reader, key=lambda m: m.timestamp)
    fd_msgs = [m for m in msgs if m.is_fd]
    assert len(fd_msgs) == 40 and len(msgs) == 80
    assert [len(m.data) for m in fd_msgs] == fd.dlc.tolist()
    assert all(m.bitrate_switch for m in fd_msgs)
