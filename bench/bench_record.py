"""Benchmark: the live recorder (MCAP + HDF5 together) against a saturated 1 Mbit/s bus.

Run ``python bench/bench_record.py [--seconds S]``. A saturated classic-CAN bus at 1 Mbit/s
carries about 8,000 frames/s (frames.md: 135 bits per 8-byte frame with stuffing -> 7,400;
8,000 is the round figure the issue uses). The frames of S seconds of bus time at that rate are
generated and decoded first (not timed: that is the acquisition's work); then
``LiveRecording`` records them as fast as it can: every frame to the MCAP (JSON, zstd, chunks
closed by size and every 0.5 s, fsync per chunk), every sample converted and appended to the
HDF5 run file. Baselines in the same run: python-can's ``BLFWriter`` alone writing the same
frames (python-can messages built beforehand, not timed), the simplest logger a lab would pick
instead; and the python ``mcap`` package's own Writer with ``json.dumps`` per frame (rigdaq's
encoding before frame blocks), MCAP only. Printed: frames/s of each, the ratio of the recorder
to ``BLFWriter``, and the bytes per frame of the MCAP (all of it: frames, decoded samples,
events, metadata) and of the BLF file.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import can
from _common import BUS_RATE, fast_rig
from mcap.writer import Writer

from rigdaq.bus.samples import SampleDecoder
from rigdaq.canmodel.frames import FLAG_NAMES, Frames
from rigdaq.record.canjson import FRAME_SCHEMA
from rigdaq.record.live import LiveRecording
from rigdaq.record.synthetic import SyntheticFrames


def _baseline(frames: list[Frames], path: Path) -> float:
    """Seconds for the python mcap Writer to write the same frames as JSON (one by one)."""
    t0 = time.perf_counter()
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("rigdaq.CanFrame", "jsonschema", json.dumps(FRAME_SCHEMA).encode())
        cid = w.register_channel("/can/rig/rx", "json", sid)
        seq = 0
        for block in frames:
            for t, i, fl, n, d in zip(
                block.t_ns.tolist(),
                block.id.tolist(),
                block.flags.tolist(),
                block.dlc.tolist(),
                block.data.tolist(),
                strict=True,
            ):
                msg = {"timestamp": {"sec": t // 10**9, "nsec": t % 10**9}, "id": i}
                msg.update({k: bool(fl & b) for k, b in FLAG_NAMES})
                msg.update(dlc=n, data=d[:n])
                w.add_message(cid, t, json.dumps(msg).encode(), t, seq)
                seq += 1
        w.finish()
    return time.perf_counter() - t0


def _blf(frames: list[Frames], path: Path) -> tuple[float, int]:
    """Seconds for python-can's BLFWriter to write the frames (messages built first, untimed)
    and the file's size."""
    messages = [m for block in frames for m in block.to_messages(channel="rig")]
    t0 = time.perf_counter()
    writer = can.BLFWriter(path)
    for m in messages:
        writer.on_message_received(m)
    writer.stop()
    return time.perf_counter() - t0, path.stat().st_size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="bus time to record [s]")
    args = ap.parse_args()
    rig, _ = fast_rig()
    rate = rig.can.sample_rate
    gen = SyntheticFrames(rig.can)
    dec = SampleDecoder(rig.can)
    n_samples = int(args.seconds * rate)
    per_poll = int(rate / 100)  # a poll every 10 ms of bus time
    polls = []
    for rx, tx in gen.blocks(n_samples, per_poll):
        polls.append((rx, tx, dec.process({"rig": rx})))
    frames = sum(len(rx) + len(tx) for rx, tx, _ in polls)
    with tempfile.TemporaryDirectory() as tmp:
        live = LiveRecording(rig, dec.columns, tmp)
        t0 = time.perf_counter()
        for rx, tx, samples in polls:
            live.add({"rig": rx}, samples)
            live.sent("rig", tx)
        rd = live.finish()
        elapsed = time.perf_counter() - t0
        size = rd.mcap.stat().st_size + rd.hdf5.stat().st_size
        mcap_mb = rd.mcap.stat().st_size / 1e6
        h5_mb = rd.hdf5.stat().st_size / 1e6
        mcap_bytes = rd.mcap.stat().st_size
        blf_s, blf_bytes = _blf([f for rx, tx, _ in polls for f in (rx, tx)], Path(tmp) / "b.blf")
        base = _baseline(
            [rx for rx, _, _ in polls][: max(1, len(polls) // 5)], Path(tmp) / "b.mcap"
        )
        base_rate = sum(len(rx) for rx, _, _ in polls[: max(1, len(polls) // 5)]) / base
    fps = frames / elapsed
    blf_fps = frames / blf_s
    print(f"recorded {frames} frames ({args.seconds:g} s of a saturated bus), {n_samples} samples")
    print(f"  MCAP {mcap_mb:.1f} MB + HDF5 {h5_mb:.1f} MB in {elapsed:.2f} s")
    print(f"  {fps:,.0f} frames/s, {size / 1e6 / elapsed:.1f} MB/s written (MCAP + HDF5)")
    print(f"  ratio to a saturated 1 Mbit/s bus ({BUS_RATE:,.0f} frames/s): {fps / BUS_RATE:.1f}x")
    print(f"  baseline python-can BLFWriter alone (same frames): {blf_fps:,.0f} frames/s")
    print(f"  ratio recorder (MCAP + HDF5) / BLFWriter: {fps / blf_fps:.2f}x")
    print(
        f"  bytes/frame: MCAP {mcap_bytes / frames:.1f} (whole file), BLF {blf_bytes / frames:.1f}"
        f"; ratio MCAP / BLF {mcap_bytes / blf_bytes:.2f}"
    )
    print(f"  baseline python mcap Writer + json.dumps, MCAP only: {base_rate:,.0f} frames/s")
    print(f"  ratio recorder (MCAP + HDF5) / baseline (MCAP only): {fps / base_rate:.1f}x")


if __name__ == "__main__":
    main()
