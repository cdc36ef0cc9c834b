"""Block decode + align + convert throughput vs a saturated 1 Mbit/s bus and vs cantools.

    python bench/bench_decode.py [--seconds 60] [--block 8000]

Frames of the default rig (6 bridge frames + actuator feedback per sample, rigs/rigdaq.dbc) are
built as arrays, then decoded, aligned by counter and converted to cell forces and 6clc loads in
blocks of ``--block`` frames (8,000 = one second of a saturated bus). Baselines measured in the
same run: a saturated bus (~8,000 frames/s of 8-byte frames at 1 Mbit/s, 135 bits worst case)
and cantools decoding the same frames one message at a time (decode only). The ratios to
cantools are given for the whole chain (decode + align + convert, which is more work than
cantools does) and for the block decoder alone (the like-for-like comparison). A second case
decodes multiplexed (two signal sets, split by the multiplexer value) and IEEE float messages
(float32 little- and big-endian, float64) against cantools the same way.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cantools
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _common import best  # noqa: E402

from bus.conftest import DBC, sample_frames  # noqa: E402
from rigdaq.bus.pipeline import Converter, converter_for  # noqa: E402
from rigdaq.bus.samples import SampleDecoder  # noqa: E402
from rigdaq.canmodel.codec import BlockDecoder  # noqa: E402
from rigdaq.canmodel.encoder import BlockEncoder  # noqa: E402
from rigdaq.canmodel.frames import Frames  # noqa: E402
from rigdaq.config import load_rig  # noqa: E402

MUX_FLOAT_DBC = """VERSION ""
BS_:
BU_: AMP HOST
BO_ 512 AMP_MUX: 8 AMP
 SG_ page M : 0|4@1+ (1,0) [0|15] "" HOST
 SG_ ch_1 m0 : 8|24@1- (1e-9,0) [0|0] "V/V" HOST
 SG_ ch_2 m0 : 32|24@1- (1e-9,0) [0|0] "V/V" HOST
 SG_ ch_3 m1 : 8|24@1- (1e-9,0) [0|0] "V/V" HOST
 SG_ ch_4 m1 : 32|24@1- (1e-9,0) [0|0] "V/V" HOST
 SG_ seq : 56|8@1+ (1,0) [0|255] "" HOST
BO_ 768 FLOATS: 8 AMP
 SG_ f_le : 0|32@1- (1,0) [0|0] "N" HOST
 SG_ f_be : 39|32@0- (2,1) [0|0] "kN" HOST
BO_ 769 DOUBLE: 8 AMP
 SG_ d : 7|64@0- (1,0) [0|0] "ue" HOST
SIG_VALTYPE_ 768 f_le : 1;
SIG_VALTYPE_ 768 f_be : 1;
SIG_VALTYPE_ 769 d : 2;
"""

SATURATED_FPS = 1_000_000 / 125  # ~8,000 frames/s (125 bits average 8-byte frame)
RIG = load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")


def converter() -> Converter:
    """The default rig's conversion chain (its geometry and the shipped cell calibrations)."""
    return converter_for(RIG)


def frame_arrays(n_samples: int) -> Frames:
    """The frames of ``n_samples`` samples, interleaved sample by sample, as one block."""
    enc = BlockEncoder(DBC)
    frames = sample_frames(enc, np.arange(n_samples))
    ids = np.array([enc.decoder.message(m).frame_id for m in frames], np.uint32)
    data = np.stack([frames[m][0] for m in frames], axis=1).reshape(-1, 8)
    return Frames.from_arrays(
        np.repeat(np.arange(n_samples) * 2_000_000, len(ids)),
        np.tile(ids, n_samples),
        8,
        data,
    )


def ours(block: Frames, step: int) -> tuple[float, int]:
    """Seconds to decode, align and convert ``block`` in pieces of ``step`` frames."""
    dec, conv = SampleDecoder(RIG.can), converter()
    n_out = 0
    t0 = time.perf_counter()
    for i in range(0, len(block), step):
        s = dec.process({"rig": block.take(slice(i, i + step))})
        n_out += len(conv.convert(s))
    n_out += len(conv.convert(dec.flush()))
    return time.perf_counter() - t0, n_out


def decode_only(block: Frames, step: int) -> float:
    """Seconds for the block decoder alone (split by id + decode every message); the DBC is
    compiled before the clock starts, as cantools' database is loaded before its own."""
    dec = BlockDecoder(DBC)
    t0 = time.perf_counter()
    for i in range(0, len(block), step):
        part = block.take(slice(i, i + step))
        for name, rows in dec.split(part).items():
            dec.decode_rows(name, part, rows)
    return time.perf_counter() - t0


def cantools_decode(block: Frames, n: int) -> float:
    """Seconds for cantools to decode the first ``n`` frames one message at a time."""
    db = BlockEncoder(DBC).decoder.db
    ids = block.id[:n].tolist()
    rows = [bytes(r) for r in block.data[:n]]
    t0 = time.perf_counter()
    for i, d in zip(ids, rows, strict=True):
        db.decode_message(i, d, decode_choices=False)
    return time.perf_counter() - t0


def mux_float_block(n: int) -> tuple[Frames, cantools.database.can.Database]:
    """``n`` frames of MUX_FLOAT_DBC: multiplexer pages 0 and 1, floats, doubles, in turn."""
    db = cantools.database.load_string(MUX_FLOAT_DBC, database_format="dbc")
    rng = np.random.default_rng(0)
    data = rng.integers(0, 256, (n, 8), dtype=np.uint8)
    kind = np.arange(n) % 4  # page 0, page 1, FLOATS, DOUBLE
    data[kind < 2, 0] = kind[kind < 2]
    ids = np.array([512, 512, 768, 769], np.uint32)[kind]
    block = Frames.from_arrays(np.arange(n) * 125_000, ids, 8, data)
    return block, db


def mux_float_case(seconds: float, step: int, cantools_frames: int) -> tuple[float, float]:
    """Block decoder and cantools frames/s on multiplexed and float messages."""
    block, db = mux_float_block(int(seconds * SATURATED_FPS))
    dec = BlockDecoder(db)

    def blocks() -> None:
        for i in range(0, len(block), step):
            part = block.take(slice(i, i + step))
            for key, rows in dec.split(part).items():
                dec.decode_rows(key, part, rows)

    m = min(cantools_frames, len(block))
    ids, rows = block.id[:m].tolist(), [bytes(r) for r in block.data[:m]]

    def one_by_one() -> None:
        for i, d in zip(ids, rows, strict=True):
            db.decode_message(i, d, decode_choices=False)

    return len(block) / best(blocks), m / best(one_by_one)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="bus seconds of frames to decode")
    p.add_argument(
        "--block",
        type=int,
        nargs="+",
        default=[8000, 65536],
        help="frames per block (8,000 = 1 s of a saturated bus; 65,536 = one full ring)",
    )
    p.add_argument("--cantools-frames", type=int, default=40_000)
    a = p.parse_args(argv)
    n_samples = int(a.seconds * SATURATED_FPS / 7)
    block = frame_arrays(n_samples)
    n = len(block)
    m = min(a.cantools_frames, n)
    ct_fps = m / min(cantools_decode(block, m) for _ in range(3))
    print(f"frames: {n:,} ({n_samples:,} samples of 7 frames)")
    print(f"cantools decode_message, one frame at a time (decode only): {ct_fps:,.0f} frames/s")
    print(f"saturated 1 Mbit/s bus: {SATURATED_FPS:,.0f} frames/s")
    ok_bus, best_ct = True, 0.0
    for step in a.block:
        t, n_out = min((ours(block, step) for _ in range(3)), key=lambda r: r[0])
        if n_out != n_samples:
            raise SystemExit(f"bench error: {n_out} samples out of {n_samples}")
        fps = n / t
        r_bus, r_ct = fps / SATURATED_FPS, fps / ct_fps
        ok_bus = ok_bus and r_bus >= 100
        best_ct = max(best_ct, r_ct)
        d_fps = n / min(decode_only(block, step) for _ in range(3))
        print(
            f"block {step:>6,} frames: rigdaq decode + align + convert {fps:,.0f} frames/s "
            f"({1e9 / fps:.0f} ns/frame) = {r_bus:.0f}x the saturated bus (need >= 100x), "
            f"{r_ct:.1f}x cantools (need >= 20x); decode alone {d_fps:,.0f} frames/s = "
            f"{d_fps / ct_fps:.1f}x cantools"
        )
    mux_fps, mux_ct = mux_float_case(a.seconds, max(a.block), a.cantools_frames)
    r_mux = mux_fps / mux_ct
    print(
        f"multiplexed + float messages, block {max(a.block):,} frames: block decoder "
        f"{mux_fps:,.0f} frames/s = {mux_fps / SATURATED_FPS:.0f}x the saturated bus "
        f"(need >= 100x), cantools {mux_ct:,.0f} frames/s: {r_mux:.1f}x cantools (need >= 20x)"
    )
    ok_mux = mux_fps / SATURATED_FPS >= 100 and r_mux >= 20
    # exit status: every block size >= 100x the bus, the best block size >= 20x cantools, and
    # the multiplexed and float case >= 100x the bus and >= 20x cantools
    return 0 if ok_bus and best_ct >= 20 and ok_mux else 1


if __name__ == "__main__":
    raise SystemExit(main())
