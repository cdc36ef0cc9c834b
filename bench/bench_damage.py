"""Benchmark: reading a damaged recording, and `rigdaq info`'s check of every chunk.

Run ``python bench/bench_damage.py [--minutes M]``. Records M minutes (default 1) of a
saturated bus (8,000 frames/s, fsync off), then times, best of 3, against the baseline of
reading the undamaged file (every chunk decompressed, CRC-checked and cut into runs):
- the same read with one chunk's length field corrupted (the reader searches forward for the
  next record) and with one bit flipped in every tenth chunk (each skipped on its CRC);
- ``run_info(verify=True)`` (what ``rigdaq info`` does) and ``run_info()`` (``--quick``).
"""

from __future__ import annotations

import argparse
import shutil
import struct
import tempfile
from pathlib import Path

from _common import best
from bench_process import record

from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.message_runs import MessageRun
from rigdaq.record.run import run_info


def _read(path: Path) -> int:
    return sum(len(r) for r in McapRunReader(path).records() if isinstance(r, MessageRun))


def _chunks(data: bytes) -> list[tuple[int, int]]:
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x06:
            out.append((pos, pos + 9 + length))
        if op == 0x02:
            break
        pos += 9 + length
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=1.0, help="bus time to record [min]")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run, frames = record(Path(tmp), args.minutes)
        mcap = run / "run.mcap"
        data = mcap.read_bytes()
        chunks = _chunks(data)
        lengths = bytearray(data)
        a, _ = chunks[len(chunks) // 2]
        lengths[a + 1 : a + 9] = struct.pack("<Q", 1 << 40)
        flips = bytearray(data)
        for a, b in chunks[::10]:
            flips[(a + b) // 2] ^= 0x10
        damaged = Path(tmp) / "damaged"
        damaged.mkdir()
        print(f"{frames} frames, {len(data) / 1e6:.1f} MB, {len(chunks)} chunks")
        base = best(lambda: _read(mcap))
        print(f"read undamaged (baseline): {base:.3f} s, {frames / base / 1e6:.2f} M frames/s")
        for name, content in (("one length field", lengths), ("every 10th chunk", flips)):
            path = damaged / "run.mcap"
            path.write_bytes(bytes(content))
            s = best(lambda p=path: _read(p))
            print(f"read with {name} damaged: {s:.3f} s = {s / base:.2f}x the baseline")
        shutil.rmtree(damaged)
        verify = best(lambda: run_info(run, verify=True))
        quick = best(lambda: run_info(run))
        print(f"info (every chunk checked): {verify:.3f} s = {verify / base:.2f}x the baseline")
        print(f"info --quick: {quick:.4f} s = {quick / base:.3f}x the baseline")


if __name__ == "__main__":
    main()
