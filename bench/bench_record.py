"""Benchmark: the live recorder (MCAP + HDF5 together) against python-can's BLFWriter, on the
frames of a recorded run at the rig's own poll size.

Run ``python bench/bench_record.py [--rounds N] [--run DIR]``. First a demo run is recorded
(``rigdaq run rigs/sequences/demo.yaml --rig rigs/multileaf-spring-only.yaml --virtual``, about a
minute; ``--run DIR`` reuses the run directory of one made before) and its MCAP read back: every
recorded message is one block of frames as the runner handed it over, one poll (about 36
received frames) or one burst of setpoints sent, in the order of their times. The received
blocks are decoded into samples first (not timed: that is the acquisition's work). Then, in
``N`` interleaved rounds (recorder, BLFWriter, recorder, BLFWriter, ...), each writes the same
frames as fast as it can:

- the recorder as a run drives it: ``LiveRecording.write`` per poll with the poll's data record
  (its frames, samples and converted block: the runner converts once per poll, for the live
  limits, recording or not), so every frame goes to the MCAP (columnar blocks, zstd, chunks
  closed by size and every 0.5 s, fsync per chunk) and every converted sample to the HDF5 run
  file; ``LiveRecording.sent`` per setpoint burst, then ``finish``;
- python-can's ``BLFWriter``, the simplest logger a lab would pick instead: the same frames as
  python-can messages (built beforehand, not timed), ``on_message_received`` per frame, then
  ``stop``.

- the recorder converting the samples itself (``LiveRecording.add``, the path of a caller
  without a runner), and that conversion alone.

Printed: frames/s of each per round and the medians, by wall clock and by CPU time (on a
loaded machine the CPU time is the steadier measure of cost), each as a ratio to BLFWriter,
and the bytes per frame of the MCAP (all of it: frames, decoded samples, events, metadata) and
of the BLF file.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import can
from _common import RIG

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.pipeline import ConvertedBlock, converter_for
from rigdaq.bus.samples import SampleDecoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config import Rig
from rigdaq.config.rig import load_rig
from rigdaq.record import canblock
from rigdaq.record.live import LiveRecording
from rigdaq.record.mcap_reader import McapRunReader

DEMO = RIG.parent / "sequences" / "demo.yaml"
WRITERS = ("recorder", "BLFWriter", "recorder converting itself", "conversion alone")


@dataclass(frozen=True)
class Handover:
    """One block as the runner handed it to the recorder: a poll's received frames with the
    samples decoded from them, or frames sent (``samples`` None)."""

    bus: str
    frames: Frames
    samples: SampleBlock | None


def _record_demo(out: Path) -> Path:
    """Record the demo run under ``out``; its run directory."""
    cmd = [sys.executable, "-m", "rigdaq", "run", str(DEMO), "--rig", str(RIG), "--virtual"]
    subprocess.run([*cmd, "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
    (mcap,) = out.glob("*/run.mcap")
    return mcap.parent


def _blocks(mcap: Path) -> list[tuple[int, str, str, Frames]]:
    """Every frame block of the run (t0 [ns], bus, direction, frames) in time order."""
    out = []
    for rec in McapRunReader(mcap).records():
        topic = getattr(getattr(rec, "channel", None), "topic", "")
        if not topic.startswith("/can/"):
            continue
        _, _, bus, direction = topic.split("/")
        for row in rec.payload:
            block = canblock.decode_block(row.tobytes())
            out.append((int(block.t_ns.min()), bus, direction, block))
    out.sort(key=lambda b: b[0])
    return out


def _handovers(rig: Rig, run_dir: Path) -> tuple[list[Handover], list[str]]:
    """The run's blocks as hand-overs, received ones decoded (untimed); the sample columns."""
    dec = SampleDecoder(rig.can)
    out = []
    for _, bus, direction, block in _blocks(run_dir / "run.mcap"):
        samples = dec.process({bus: block}) if direction == "rx" else None
        out.append(Handover(bus, block, samples))
    return out, list(dec.columns)


def _convert(rig: Rig, handovers: list[Handover]) -> tuple[float, float, list[ConvertedBlock]]:
    """Seconds (wall clock, CPU) to convert every poll's samples, and the converted blocks."""
    t0, c0 = time.perf_counter(), time.process_time()
    conv = converter_for(rig)
    out = [conv.convert(h.samples) for h in handovers if h.samples is not None and len(h.samples)]
    return time.perf_counter() - t0, time.process_time() - c0, out


def _recorder(
    rig: Rig,
    columns: list[str],
    handovers: list[Handover],
    tmp: Path,
    converted: list[ConvertedBlock] | None = None,
) -> tuple[float, float, int]:
    """Seconds (wall clock, CPU of the process) for the recorder to record the hand-overs (with
    the ``converted`` blocks made before, if given), and the MCAP's size [bytes]."""
    t0, c0 = time.perf_counter(), time.process_time()
    live = LiveRecording(rig, columns, tmp)
    blocks = iter(converted or ())
    for h in handovers:
        if h.samples is None:
            live.sent(h.bus, h.frames)
        elif converted is None:
            live.add({h.bus: h.frames}, h.samples)
        else:  # as the runner's recorder subscriber does: the poll's data record, converted
            live.write({h.bus: h.frames}, h.samples, next(blocks) if len(h.samples) else None)
    rd = live.finish()
    return time.perf_counter() - t0, time.process_time() - c0, rd.mcap.stat().st_size


def _blf(messages: list[can.Message], path: Path) -> tuple[float, float, int]:
    """Seconds (wall clock, CPU) for python-can's BLFWriter to write the messages, and the
    file's size."""
    t0, c0 = time.perf_counter(), time.process_time()
    writer = can.BLFWriter(path)
    for m in messages:
        writer.on_message_received(m)
    writer.stop()
    return time.perf_counter() - t0, time.process_time() - c0, path.stat().st_size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds of each writer")
    ap.add_argument("--run", type=Path, help="run directory of a demo run recorded before")
    args = ap.parse_args()
    rig = load_rig(RIG)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        run_dir = args.run or _record_demo(tmp / "demo")
        handovers, columns = _handovers(rig, run_dir)
        messages = [m for h in handovers for m in h.frames.to_messages(channel=h.bus)]
        frames = len(messages)
        polls = [h for h in handovers if h.samples is not None]
        per_poll = sum(len(h.frames) for h in polls) / len(polls)
        print(f"recorded run: {frames} frames, {len(polls)} polls ({per_poll:.1f} frames a poll)")
        rates: dict[str, list[tuple[float, float]]] = {k: [] for k in WRITERS}
        for k in range(args.rounds):  # interleaved: A B C A B C ...
            *conv_s, converted = _convert(rig, handovers)
            *own_s, mcap_bytes = _recorder(rig, columns, handovers, tmp / f"a{k}", converted)
            *blf_s, blf_bytes = _blf(messages, tmp / f"b{k}.blf")
            *full_s, _ = _recorder(rig, columns, handovers, tmp / f"c{k}")
            for name, (wall, cpu) in zip(WRITERS, (own_s, blf_s, full_s, conv_s), strict=True):
                rates[name].append((frames / wall, frames / cpu))
            line = ", ".join(f"{n} {r[-1][0]:,.0f} ({r[-1][1]:,.0f})" for n, r in rates.items())
            print(f"  round {k + 1}, frames/s (by CPU time): {line}")
    for what, i in (("wall clock", 0), ("CPU time", 1)):
        med = {n: statistics.median(x[i] for x in r) for n, r in rates.items()}
        blf = med["BLFWriter"]
        print(f"  by {what}, median of {args.rounds} rounds [frames/s]:")
        for name, rate in med.items():
            print(f"    {name:<28} {rate:>10,.0f}  {rate / blf:5.2f}x BLFWriter")
    print(
        f"  bytes/frame: MCAP {mcap_bytes / frames:.1f} (whole file), BLF {blf_bytes / frames:.1f}"
        f"; ratio MCAP / BLF {mcap_bytes / blf_bytes:.2f}"
    )


if __name__ == "__main__":
    main()
