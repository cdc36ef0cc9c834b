"""Benchmark: the vectorised metrics on 10 million samples vs a plain-Python loop on a subset.

Run ``python bench/bench_metrics.py``. The issue asks for 10 million samples in under a second;
the ratio compares per-sample cost with a straightforward loop measured in the same run.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from _common import best

from rigdaq.analysis.metrics import modified_re, russell, sprague_geers

N = 10_000_000
N_LOOP = 200_000


def _plain(m: list[float], p: list[float]) -> tuple[float, float, float]:
    smm = spp = spm = 0.0
    values = []
    for mi, pi in zip(m, p, strict=True):
        smm += mi * mi
        spp += pi * pi
        spm += mi * pi
        if mi == 0.0:
            values.append(0.0 if pi == 0.0 else 100.0)
        else:
            values.append(min(abs((pi - mi) / mi) * 100.0, 100.0))
    nonzero = [v for v in values if v != 0.0]
    mean = sum(nonzero) / len(nonzero)
    p_mean = sum(v <= mean for v in values) / len(values)
    sg = math.sqrt(spp / smm) - 1.0
    phase = math.acos(spm / math.sqrt(smm * spp)) / math.pi
    return sg, phase, p_mean


def main() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 2000.0, N)
    m = -20_000.0 + 20_000.0 * np.sin(2 * np.pi * 0.25 * t)
    p = m * 1.05 + rng.normal(0.0, 200.0, N)

    def all_three() -> None:
        sprague_geers(m, p)
        russell(m, p)
        modified_re(m, p, level=10.0, noise_floor=25.0)

    fast = best(all_three)
    per_metric = {
        "sprague_geers": best(functools.partial(sprague_geers, m, p)),
        "russell": best(functools.partial(russell, m, p)),
    }
    per_metric["modified_re"] = best(lambda: modified_re(m, p, level=10.0, noise_floor=25.0))
    ml, pl = m[:N_LOOP].tolist(), p[:N_LOOP].tolist()
    slow = best(lambda: _plain(ml, pl), repeat=1) * N / N_LOOP
    print(f"samples: {N:,}")
    for name, seconds in per_metric.items():
        print(f"  {name:14s} {seconds:7.3f} s")
    print(f"all three metrics: {fast:.3f} s for {N:,} samples ({fast / N * 1e9:.1f} ns/sample)")
    print(f"plain-Python loop (S&G + m%RE, extrapolated from {N_LOOP:,}): {slow:.1f} s")
    print(f"speed-up vs plain Python: {slow / fast:.0f}x; under 1 s: {fast < 1.0}")


if __name__ == "__main__":
    main()
