"""Short synthetic recordings for the catalog and campaign tests: real live runs (MCAP + HDF5)
of a rig loaded with a calibration directory of the test's own, so a test can recalibrate."""

from __future__ import annotations

import shutil
from pathlib import Path

from rigdaq.bus.samples import SampleDecoder
from rigdaq.config import load_rig
from rigdaq.config.calwrite import write_calibration
from rigdaq.record.live import LiveRecording
from rigdaq.record.run import RunDir
from rigdaq.record.synthetic import SyntheticFrames

ROOT = Path(__file__).resolve().parents[2]
RIGS = ROOT / "rigs"
SEQUENCE = "rigdaq: sequence/1\nname: campaign-test\nsteps:\n  - tare: {duration: 1 s}\n"


def calibration_copy(dest: Path) -> Path:
    """A copy of the shipped calibration directory (the thesis values)."""
    shutil.copytree(ROOT / "calibration", dest)
    return dest


def record_run(
    root: Path,
    calibration: Path,
    rig: str = "multileaf-spring-only",
    samples: int = 1500,
    seed: int = 0,
    abort: str = "",
) -> RunDir:
    """One finished run: a tare step, then a signal step, of synthetic frames (``abort``: the
    signal step ends aborted for that reason)."""
    r = load_rig(RIGS / f"{rig}.yaml", calibration_dir=calibration)
    dec = SampleDecoder(r.can)
    live = LiveRecording(
        r, dec.columns, root, sequence=SEQUENCE, recorder_options={"flush_interval": 0.2}
    )
    gen = SyntheticFrames(r.can, seed=seed)
    live.step_start(0, "tare", "tare", sample=0)
    for i, (rx, tx) in enumerate(gen.blocks(samples, 100)):
        live.add({"rig": rx}, dec.process({"rig": rx}))
        live.sent("rig", tx)
        if i == 6:
            live.tare(50, 550)
            live.step_end(0, sample=699)
            live.step_start(1, "signal 3", "signal", sample=700)
    live.add({}, dec.flush())
    if abort:
        live.step_end(1, "aborted", abort, sample=samples - 1)
        live.event("abort", abort, reason=abort)
    else:
        live.step_end(1, sample=samples - 1)
    return live.finish(dec.health.snapshot())


def recalibrate(cal: Path, cell: str = "L4", e: float = 205e9) -> None:
    """A new calibration record of ``cell``, as ``rigdaq calibrate`` writes it."""
    write_calibration(
        cal / f"{cell}.yaml",
        cell,
        e,
        9.604e-05,
        method="minimax",
        source="test recalibration",
        date="2026-12-01",
    )
