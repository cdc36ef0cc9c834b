"""Helpers shared by the benchmark scripts (run as ``python bench/bench_x.py``, so this folder is
on ``sys.path``)."""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from rigdaq.config import Rig
from rigdaq.config.rig import parse_rig

BUS_RATE = 8000.0  # frames/s on a saturated 1 Mbit/s bus
RIG = Path(__file__).resolve().parents[1] / "rigs" / "multileaf-spring-only.yaml"


def best(func: Callable[[], Any], repeat: int = 3) -> float:
    """The shortest of ``repeat`` timed calls of ``func`` [s]."""
    shortest = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        shortest = min(shortest, time.perf_counter() - start)
    return shortest


def fast_rig() -> tuple[Rig, str]:
    """The default rig with its sample clock at 1 kHz: 8 frames a sample make 8,000 frames/s
    (the shipped 500 Hz gives 4,000). Returns the rig and its YAML text to embed."""
    data = yaml.safe_load(RIG.read_text())
    data["can"]["sample_rate"] = f"{BUS_RATE / 8:g} Hz"
    return parse_rig(RIG, data), yaml.safe_dump(data)


def _busy() -> None:
    while True:
        pass


def _fsync_writer(path: str) -> None:
    block = os.urandom(1 << 20)
    with open(path, "wb") as f:
        while True:
            f.write(block)
            f.flush()
            os.fsync(f.fileno())
            f.seek(0)


def start_load(path: str) -> list[mp.Process]:
    """The load the real-time benches run beside: two busy processes per core and a disk
    writer that fsyncs 1 MiB at a time into ``path``, started (``kill()`` each to stop)."""
    load = [mp.Process(target=_busy, daemon=True) for _ in range(2 * (os.cpu_count() or 1))]
    load.append(mp.Process(target=_fsync_writer, args=(path,), daemon=True))
    for p in load:
        p.start()
    return load
