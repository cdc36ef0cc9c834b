"""Shared fixtures of the recording tests: the default rig and a live recording helper."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigdaq.bus.samples import SampleDecoder
from rigdaq.config import Rig, load_rig
from rigdaq.record.live import LiveRecording
from rigdaq.record.run import RunDir
from rigdaq.record.synthetic import SyntheticFrames

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"


@pytest.fixture(scope="session")
def rig() -> Rig:
    return load_rig(RIG)


def record_live(
    rig: Rig,
    root: Path,
    samples: int = 3000,
    per_block: int = 37,
    tare_block: int = 20,
    chunk_size: int = 1 << 20,
    flush_interval: float = 0.2,
) -> RunDir:
    """A finished live run of synthetic frames: a tare step, then a signal step."""
    dec = SampleDecoder(rig.can)
    options = {"flush_interval": flush_interval, "chunk_size": chunk_size}
    live = LiveRecording(rig, dec.columns, root, recorder_options=options)
    gen = SyntheticFrames(rig.can)
    live.step_start(0, "tare", "tare")
    for i, (rx, tx) in enumerate(gen.blocks(samples, per_block)):
        live.add({"rig": rx}, dec.process({"rig": rx}))
        live.sent("rig", tx)
        if i == tare_block:
            live.tare(100, 600)
            live.step_end(0)
            live.step_start(1, "signal 3", "signal")
    live.add({}, dec.flush())
    live.step_end(1)
    return live.finish(dec.health.snapshot())


@pytest.fixture(scope="session")
def live_run(rig: Rig, tmp_path_factory: pytest.TempPathFactory) -> RunDir:
    return record_live(rig, tmp_path_factory.mktemp("recordings"))
