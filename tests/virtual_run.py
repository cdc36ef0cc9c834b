"""Shared by the tests that need a recording: one virtual-rig run of a sequence text."""

from __future__ import annotations

from pathlib import Path

from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.sequence.runner import Runner
from rigdaq.sim.drivers import SteppedDriver

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"


def record_virtual_run(base: Path, sequence: str, channel: str, root: Path | None = None) -> Path:
    """Run the sequence text ``sequence`` (written to ``base/sequence.yaml``) on the stepped
    virtual rig of the default rig file on the virtual bus ``channel``; the run directory goes
    under ``root`` (default ``base``). Returns the run directory of the successful run."""
    base.mkdir(parents=True, exist_ok=True)
    seq_path = base / "sequence.yaml"
    seq_path.write_text(sequence)
    rig = load_rig(RIG)
    driver = SteppedDriver(rig, channel=channel)
    try:
        result = Runner(rig, load_sequence(seq_path), driver, root=root or base).run()
    finally:
        driver.close()
    assert result.status == "success", result.reason
    return result.run.path
