"""Benchmark: neural-network emulator evaluation vs EPLS force on the same displacement input.

Run ``python bench/bench_nn.py``. Kat (2012) found its NN 3x faster than its EPLS (0.0792 s vs
0.2429 s in MATLAB); the issue demands the reverse here. Both run on one input in one run.
"""

from __future__ import annotations

import functools

from _common import best

from rigdaq.analysis.epls import ElasticLinear, ElasticNonlinear
from rigdaq.analysis.nn import grey_box_path, train_neural_spring

N = 2_000_000
FS = 100.0


def main() -> None:
    spring = ElasticNonlinear(4e6, 1.5e6, 1.2e6, 0.87)
    linear = ElasticLinear(4e6, 1.5e6, 1.2e6)
    _, train_x = grey_box_path(-0.07, 0.01, reversals=40, sample_rate=25.0, seed=1)
    nets = {
        "NN 2-15-1 (x, velocity)": train_neural_spring(
            train_x, spring.force(train_x), dt=1 / 25.0, max_nfev=100
        ),
        "NN 4-15-1 (x, 3 plays)": train_neural_spring(
            train_x, spring.force(train_x), inputs="play", max_nfev=100
        ),
    }
    _, x = grey_box_path(-0.07, 0.01, reversals=round(N / (FS * 2)), sample_rate=FS, seed=2)
    x = x[:N]
    dt = 1.0 / FS
    for net in nets.values():
        net.force(x[:1000], dt)  # compile the play kernel outside the timing
    spring.force(x[:1000])
    linear.force(x[:1000])
    times = {
        "EPLS elastic-nonlinear": best(lambda: spring.force(x), repeat=5),
        "EPLS elastic-linear": best(lambda: linear.force(x), repeat=5),
    }
    for name, net in nets.items():
        times[name] = best(functools.partial(net.force, x, dt), repeat=3)
    print(f"samples: {x.size:,}")
    for name, seconds in times.items():
        rate = x.size / seconds / 1e6
        print(f"  {name:26s} {seconds * 1e3:8.1f} ms  {rate:7.1f} M samples/s")
    epls = times["EPLS elastic-nonlinear"]
    for name in nets:
        print(
            f"NN / EPLS time ratio ({name}): {times[name] / epls:.1f}x (EPLS faster: "
            f"{times[name] > epls})"
        )
    print("Kat (2012), MATLAB: EPLS 0.2429 s, NN 0.0792 s (NN / EPLS = 0.33x)")


if __name__ == "__main__":
    main()
