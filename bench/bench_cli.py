"""Benchmark: start-up time of the command line (``rigdaq --version`` and ``--help``).

Run ``python bench/bench_cli.py [--repeat N]``. Each command runs in a fresh interpreter, as a
user types it; the baseline measured in the same run is ``python -c pass`` (the interpreter's
own start). Commands import their heavy dependencies (numpy, scipy, numba, matplotlib,
python-can, asammdf, ...) only in their handlers, so both should stay well under 0.5 s.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from _common import best

CASES = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "rigdaq --version": [sys.executable, "-m", "rigdaq", "--version"],
    "rigdaq --help": [sys.executable, "-m", "rigdaq", "--help"],
    "rigdaq export --help": [sys.executable, "-m", "rigdaq", "export", "--help"],
}


def _run(argv: list[str]) -> None:
    subprocess.run(argv, capture_output=True, check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs per command (best is kept)")
    args = ap.parse_args()
    times = {name: best(lambda argv=argv: _run(argv), args.repeat) for name, argv in CASES.items()}
    base = times["python -c pass"]
    for name, t in times.items():
        print(f"{name:<22} {t * 1e3:7.1f} ms  {t / base:5.1f} x python -c pass")


if __name__ == "__main__":
    main()
