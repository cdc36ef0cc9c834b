"""Drive signals: displacement signals 1-5, sines, sweeps, calibration force signals, limits.

Pure numpy: functions take numbers and return ``(t, y)`` arrays; the library definition comes
in as a plain dict (``rigs/signals.yaml`` as read by the caller). Kat (2012), digest sections
1 and 3.

Signals by name
    make_signal, displacement_signal, default_library, parse_library, DEFAULT_LIBRARY
Generators
    sine_blocks, band_limited_random, sine_sweep, shakedown_sine, level_history
Helpers
    smooth_steps, time_grid, sweep_frequency, sweep_phase, rms_about_zero, unit_noise
Limits
    check_limits, finite_differences, LimitViolation, SignalPeaks
"""

from rigdaq.signals.bandlimited import band_limited_random, rms_about_zero, unit_noise
from rigdaq.signals.default_library import DEFAULT_LIBRARY
from rigdaq.signals.definitions import (
    UNITS,
    BlocksSignal,
    HistorySignal,
    RandomSignal,
    SignalDefinition,
    SignalLibrary,
    SweepSignal,
    parse_library,
)
from rigdaq.signals.displacement import Block, sine_blocks
from rigdaq.signals.force import level_history, shakedown_sine
from rigdaq.signals.library import default_library, displacement_signal, make_signal
from rigdaq.signals.limits import LimitViolation, SignalPeaks, check_limits, finite_differences
from rigdaq.signals.ramps import smooth_steps, time_grid
from rigdaq.signals.sweep import sine_sweep, sweep_frequency, sweep_phase

__all__ = [
    "DEFAULT_LIBRARY",
    "UNITS",
    "Block",
    "BlocksSignal",
    "HistorySignal",
    "LimitViolation",
    "RandomSignal",
    "SignalDefinition",
    "SignalLibrary",
    "SignalPeaks",
    "SweepSignal",
    "band_limited_random",
    "check_limits",
    "default_library",
    "displacement_signal",
    "finite_differences",
    "level_history",
    "make_signal",
    "parse_library",
    "rms_about_zero",
    "shakedown_sine",
    "sine_blocks",
    "sine_sweep",
    "smooth_steps",
    "sweep_frequency",
    "sweep_phase",
    "time_grid",
    "unit_noise",
]
