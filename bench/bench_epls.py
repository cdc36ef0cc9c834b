"""Samples per second of the three EPLS formulations, compiled vs the same loop in plain Python.

Run ``python bench/bench_epls.py [N]``. The compiled kernels run on N samples (default
10 million) of a random-ish displacement path; the baseline runs the identical kernel source
with numba disabled (``NUMBA_DISABLE_JIT=1``, in a child process of this run) on a subset and is
extrapolated per sample. Prints samples/s and the speed-up; the issue asks >= 50 M samples/s.
"""

import os
import subprocess
import sys
import time

import numpy as np

SUBSET = 200_000


def path(n: int, seed: int = 0) -> np.ndarray:
    """Band-limited random-like path (1 kHz, sums of sines) plus a little sensor noise [m]."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    x = np.full(n, -0.015)
    for f, a in zip(rng.uniform(0.05, 0.6, 6), rng.uniform(0.001, 0.005, 6), strict=True):
        x += a * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    return x + rng.normal(0, 2e-6, n)


def models() -> dict:
    from rigdaq.analysis.epls import ElasticLinear, ElasticNonlinear, SmoothEPLS

    return {
        "elastic-linear": ElasticLinear(4.5e6, 1.55e6, 1.2e6),
        "elastic-nonlinear": ElasticNonlinear(4.5e6, 1.55e6, 1.2e6, 0.87),
        "smooth (n=4)": SmoothEPLS(4.5e6, 1.55e6, 1.2e6),
        "smooth (n=3, pow)": SmoothEPLS(4.5e6, 1.55e6, 1.2e6, 3.0),
    }


def rate(model: object, x: np.ndarray, repeat: int) -> float:
    """Best-of-repeat samples per second of model.force(x)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        model.force(x)  # type: ignore[attr-defined]
        best = min(best, time.perf_counter() - t0)
    return x.size / best


def baseline() -> None:
    x = path(SUBSET)
    for name, model in models().items():
        print(f"{name}\t{rate(model, x, 1)}")


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000_000
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    child = subprocess.run(
        [sys.executable, __file__, "--baseline"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    python = dict(line.split("\t") for line in child.stdout.splitlines())
    x = path(n)
    print(f"{n:,} samples; plain Python on {SUBSET:,} samples, extrapolated per sample")
    head = ("model", "compiled [M/s]", "ns/sample", "python [M/s]", "ratio")
    print(f"{head[0]:20s} {head[1]:>15s} {head[2]:>10s} {head[3]:>13s} {head[4]}")
    for name, model in models().items():
        model.force(x[:10])  # compile (or load the cache) outside the timing
        fast = rate(model, x, 3)
        slow = float(python[name])
        cols = f"{fast / 1e6:15.1f} {1e9 / fast:10.2f} {slow / 1e6:13.3f} {fast / slow:6.0f}x"
        print(f"{name:20s} {cols}")


if __name__ == "__main__":
    if sys.argv[1:] == ["--baseline"]:
        baseline()
    else:
        main()
