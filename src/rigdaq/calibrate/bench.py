"""What every calibration bench shares: the reference's overload column and the columns of a
phase the procedure needs.

The benches themselves are chosen by the command handler (:mod:`rigdaq.commands.calibrate`):
the rig's bus (:class:`~rigdaq.calibrate.busbench.BusBench`) or the virtual calibration rig
(:class:`rigdaq.sim.calbench.VirtualBench`, simulator code, in sim/).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rigdaq.bus.align import SampleBlock
from rigdaq.calibrate.phases import Phase, PhaseData
from rigdaq.config.can import CanConfig

FrameSink = Callable[[str, Any, str], object]


def reference_overload_column(config: CanConfig) -> str:
    """The decoded column of the reference amplifier's overload bit."""
    ref = next(c for c in config.channels if c.name == "reference")
    return f"{ref.message}.overload"


def phase_data(phase: Phase, samples: SampleBlock, overload_column: str) -> PhaseData:
    """The columns the procedure needs, from the aligned samples of a phase."""
    over = samples.values.get(overload_column)
    return PhaseData(
        phase,
        samples.sample,
        samples["cell"],
        samples["reference"],
        np.zeros(len(samples), bool) if over is None else np.nan_to_num(over) > 0,
    )
