"""One validation for ``rigdaq check`` and ``rigdaq run``: what a run would trip over, early.

Loading a rig (:func:`rigdaq.config.load_rig`) checks each key on its own (types, units,
names, files, enumerations). :func:`validate_rig` checks the loaded rig as a whole: every
assigned cell and the actuator have a CAN channel, no two channels read one signal, the
setpoint rate divides the sample clock, and every physical quantity is plausible. A value
outside its hard range is refused; one outside its usual range (a user may really mean it) is
a warning, and refused unless ``force``. :func:`validate_sequence` bounds a sequence's size
against the rig's setpoint rate and its tares against the sample clock. The ranges are tabled
in the README ("Plausible values").
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rigdaq.config._reader import load_yaml
from rigdaq.config.rig import Rig
from rigdaq.config.sequence import SequenceConfig
from rigdaq.errors import ConfigError
from rigdaq.signals import SignalLibrary, parse_library

__all__ = ["RANGES", "Range", "signal_library", "validate_rig", "validate_sequence"]


@dataclass(frozen=True)
class Range:
    """Hard bounds (refused outside) and usual bounds (a warning outside) of one quantity."""

    hard: tuple[float, float]
    usual: tuple[float, float]
    unit: str


RANGES: dict[str, Range] = {
    "youngs_modulus": Range((1e9, 1e12), (150e9, 250e9), "Pa"),
    "area": Range((1e-7, 1e-2), (1e-5, 1e-3), "m^2"),
    "gauge_factor": Range((0.1, 250.0), (1.5, 4.0), "1"),
    "hanger": Range((0.01, 5.0), (0.1, 1.5), "m"),
    "geometry": Range((0.0, 1.0), (0.0, 0.3), "m"),
    "cell_force": Range((1.0, 1e7), (100.0, 2e5), "N"),
    "actuator_force": Range((-1e7, 1e7), (-5e5, 5e5), "N"),
    "stroke": Range((-1.0, 1.0), (-0.3, 0.3), "m"),
    "velocity": Range((1e-4, 10.0), (1e-3, 2.0), "m/s"),
    "acceleration": Range((1e-3, 1000.0), (0.01, 200.0), "m/s^2"),
    "tracking_error": Range((1e-5, 1.0), (1e-4, 0.05), "m"),
    "sample_rate": Range((1.0, 1e5), (50.0, 1e4), "Hz"),
    "bitrate": Range((1e3, 8e6), (1e4, 1e6), "bit/s"),
}
"""Plausible values of a rig's physical quantities, SI units (the README tables them)."""

MAX_SETPOINTS = 36_000_000
"""Most setpoints a sequence's fixed-length steps may plan (20 h at 500 Hz, 288 MB)."""
MIN_TARE_SAMPLES = 10
"""Fewest samples at the rig's sample clock a tare may average: the zero is their mean, so 10
samples hold its noise to a third of one sample's; fewer is a slip of the unit (1 ns for 1 s)."""


def _quantities(rig: Rig) -> Iterator[tuple[Path, str, str, float]]:
    """(file, key path, range name, value) of every ranged quantity of a rig."""
    for _, cal in sorted(rig.calibrations.items()):
        if cal.youngs_modulus is not None:
            yield cal.path, "youngs_modulus", "youngs_modulus", cal.youngs_modulus
        yield cal.path, "area", "area", cal.area
    p = rig.path
    yield p, "amplifier.gauge_factor", "gauge_factor", rig.amplifier.gauge_factor
    yield p, "hangers.front", "hanger", rig.hangers.front
    yield p, "hangers.rear", "hanger", rig.hangers.rear
    for lc in rig.loadcells:
        for k, v in vars(lc.geometry).items():
            if k.startswith("d"):
                yield p, f"loadcells.{lc.name}.geometry.{k}", "geometry", abs(float(v))
    lim = rig.limits
    yield p, "limits.cell_force", "cell_force", lim.cell_force
    for i, v in enumerate(lim.actuator_force):
        yield p, f"limits.actuator_force[{i}]", "actuator_force", v
    for i, v in enumerate(lim.stroke):
        yield p, f"limits.stroke[{i}]", "stroke", v
    yield p, "limits.velocity", "velocity", lim.velocity
    yield p, "limits.acceleration", "acceleration", lim.acceleration
    yield p, "limits.tracking_error", "tracking_error", lim.tracking_error
    yield p, "can.sample_rate", "sample_rate", rig.can.sample_rate
    for b in rig.can.buses:
        yield p, f"can.buses.{b.name}.bitrate", "bitrate", float(b.bitrate)


def _plausibility(rig: Rig) -> list[ConfigError]:
    warnings = []
    for file, key, name, value in _quantities(rig):
        r = RANGES[name]
        lo, hi = r.hard
        if not lo <= value <= hi:
            raise ConfigError(file, key, value, f"a value in [{lo:g}, {hi:g}] {r.unit}")
        lo, hi = r.usual
        if not lo <= value <= hi:
            warnings.append(
                ConfigError(file, key, value, f"usually [{lo:g}, {hi:g}] {r.unit} (--force to use)")
            )
    return warnings


def _channels(rig: Rig) -> None:
    can, p = rig.can, rig.path
    names = {c.name for c in can.channels}
    for lc in rig.loadcells:
        for pos, cell in zip(("X1", "X2", "Y", "Z1", "Z2", "Z3"), lc.cells, strict=True):
            if cell not in names:
                where = f"loadcells.{lc.name}.cells.{pos}"
                raise ConfigError(p, "can.channels", cell, f"a channel for cell {cell} ({where})")
    for needed in ("displacement", "actuator_force"):
        if needed not in names:
            raise ConfigError(p, "can.channels", needed, "a channel for the actuator's " + needed)
    seen: dict[tuple[str, str, str], str] = {}
    for c in can.channels:
        src = (c.bus, c.message, c.signal)
        if src in seen:
            raise ConfigError(
                p,
                f"can.channels.{c.name}",
                "/".join(src),
                f"a signal no other channel reads (channel {seen[src]} reads it)",
            )
        seen[src] = c.name
    ratio = can.sample_rate / can.setpoint.rate
    if can.setpoint.rate > can.sample_rate or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ConfigError(
            p,
            "can.setpoint.rate",
            can.setpoint.rate,
            f"a whole divisor of the sample clock can.sample_rate ({can.sample_rate:g} Hz)",
        )


def validate_rig(rig: Rig, *, force: bool = False) -> list[str]:
    """Check a loaded rig as ``run`` will use it; return the warnings (one line each).

    Raises
    ------
    ConfigError
        Something ``run`` would trip over, a value outside its hard range, or (unless
        ``force``) one outside its usual range.
    """
    _channels(rig)
    warnings = _plausibility(rig)
    if warnings and not force:
        raise warnings[0]
    return [f"warning: {w}" for w in warnings]


def signal_library(path: str | Path) -> tuple[SignalLibrary | None, Path | None]:
    """The signal library file ``path`` parsed, or (None, None) for the built-in library
    (identical to ``rigs/signals.yaml``) where no such file exists."""
    p = Path(path)
    if not p.is_file():
        return None, None
    return parse_library(load_yaml(p), str(p)), p


def validate_sequence(seq: SequenceConfig, rig: Rig) -> None:
    """Refuse a sequence too big for the rig (more than MAX_SETPOINTS in its fixed-length
    steps) or with a tare shorter than MIN_TARE_SAMPLES samples at the rig's sample clock.
    The plan itself (unknown signals, stroke, velocity, acceleration) is checked above config,
    by :func:`rigdaq.sequence.plan.checked_plan`, which runs this first."""
    rate = rig.can.sample_rate
    for i, s in enumerate(seq.steps):
        if s.kind == "tare" and s.duration * rate < MIN_TARE_SAMPLES:
            raise ConfigError(
                seq.path,
                f"steps[{i}].tare.duration",
                f"{s.duration:g} s",
                f"a tare of at least {MIN_TARE_SAMPLES / rate:g} s ({MIN_TARE_SAMPLES} samples "
                f"at the rig's {rate:g} Hz, {rig.path.name})",
            )

    seconds = sum(s.duration + s.ramp for s in seq.steps)
    planned = seconds * rig.can.setpoint.rate
    if planned > MAX_SETPOINTS:
        raise ConfigError(
            seq.path,
            "steps",
            f"{seconds:g} s of steps",
            f"at most {MAX_SETPOINTS / rig.can.setpoint.rate:g} s at "
            f"{rig.can.setpoint.rate:g} Hz ({MAX_SETPOINTS} setpoints)",
        )
