"""The five steps of calibrating a uni-axial cell (Kat 2012, App. A.1), on any bench.

1. zero-return check: ``check_cycles`` load/unload cycles of the shakedown sine, a zero dwell
   after each; the offset cell - reference after each unloading is measured;
2. shakedown: batches of ``shakedown_batch`` cycles, each ending in a zero dwell, until the
   offset is below ``zero_return_tolerance``; after ``max_shakedown_cycles`` the cell is refused;
3. calibration load history; E by the minimax fit (the thesis's) and by least squares;
4. checks: E within ``modulus_range`` (steel) unless forced, max and rms error, hysteresis,
   zero return after the history;
5. (the caller) write ``calibration/CELL.yaml`` keeping the history (:mod:`.record`).

A bench is anything with ``rate`` and ``drive(phase) -> PhaseData``: the virtual calibration
rig (:class:`~rigdaq.sim.calbench.VirtualBench`) or a recorded run replayed
(:class:`~rigdaq.calibrate.session.ReplayBench`), so the offline fit is the same code.
Before step 1 the cell's bridge zero is taken at rest (tare).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rigdaq.calibrate.checks import (
    check_reference,
    provisional_stiffness,
    strain,
    zero_offsets,
)
from rigdaq.calibrate.phases import (
    Phase,
    PhaseData,
    calibration_phase,
    cycles_phase,
    dwell_runs,
    tare_phase,
)
from rigdaq.config.calrig import CalibrationRig
from rigdaq.errors import CalibrationError
from rigdaq.loadcell.calstats import Iso376, hysteresis, iso376_statistics
from rigdaq.loadcell.uniaxial import ModulusFit, fit_youngs_modulus

Progress = Callable[[str], None]


class PhaseSource(Protocol):
    """Where the phases come from: ``drive`` one phase, get its samples. A live bench
    (:class:`rigdaq.devices.Bench`) is one; a recorded run replayed
    (:class:`~rigdaq.calibrate.session.ReplayBench`) is another."""

    rate: float

    def drive(self, phase: Phase) -> PhaseData: ...


@dataclass(frozen=True)
class CalibrationResult:
    """Everything a calibration found (the content of the calibration report)."""

    cell: str
    area: float  # [m^2] trusted, not fitted (Kat 2012)
    area_source: str
    minimax: ModulusFit
    lstsq: ModulusFit
    full_scale: float  # [N] largest |reference| of the calibration history
    hysteresis: float  # [N] largest |loading - unloading| error at equal reference force
    zero_return: float  # [N] offset after the calibration history
    check_offsets: tuple[float, ...]  # [N] after each cycle of the first check
    shakedown: tuple[tuple[int, float], ...]  # (cycles so far, offset [N]) after each cycle
    tare_ratio: float  # [V/V] bridge zero at rest
    forced: bool
    tolerance: float = 0.0  # [N] the zero-return tolerance the shakedown aimed for
    iso376: Iso376 | None = None
    repeat_moduli: tuple[float, ...] = field(default=())

    @property
    def youngs_modulus(self) -> float:
        """The calibrated E [Pa] (minimax)."""
        return self.minimax.youngs_modulus

    @property
    def stiffness(self) -> float:
        """E A [N]."""
        return self.youngs_modulus * self.area

    @property
    def shakedown_cycles(self) -> int:
        """Shakedown cycles run (after the check cycles)."""
        return self.shakedown[-1][0] if self.shakedown else 0

    def percent_of_full_scale(self, value: float) -> float:
        """``value`` [N] in percent of :attr:`full_scale`."""
        return value / self.full_scale * 100.0


@dataclass(frozen=True)
class CalibrationData:
    """The samples behind a result, for the report and ``calibration.npz``."""

    reference: NDArray[np.float64]  # [N] calibration history, reference
    strain: NDArray[np.float64]  # [-] cell strain, tared
    cell_force: NDArray[np.float64]  # [N] eps E A with the minimax E
    lstsq_force: NDArray[np.float64]  # [N] with the least-squares E


def _say(progress: Progress | None, text: str) -> None:
    if progress is not None:
        progress(text)


def check_plan(calrig: CalibrationRig, rate: float) -> None:
    """Refuse, before anything moves, force histories beyond the reference or the limits."""
    history = calibration_phase(rate, library=calrig.procedure.history)
    shakedown = cycles_phase("s", "shakedown", 1, rate, dwell_each=False)
    peak = max(float(np.max(np.abs(p.command))) for p in (history, shakedown))
    lo, hi = calrig.force_limits
    if peak >= calrig.reference_full_scale:
        raise CalibrationError(
            f"the load histories reach {peak:.0f} N, beyond the reference cell's full scale "
            f"{calrig.reference_full_scale:.0f} N ({calrig.path}: reference.full_scale): "
            "the reference would saturate"
        )
    for p in (history, shakedown):
        if p.command.min() < lo or p.command.max() > hi:
            raise CalibrationError(
                f"the {p.kind} history leaves the rig's force limits [{lo:.0f}, {hi:.0f}] N"
            )


class _Steps:
    """The state of one calibration while its steps run."""

    def __init__(
        self, calrig: CalibrationRig, cell: str, bench: PhaseSource, progress: Progress | None
    ) -> None:
        self.calrig, self.cell, self.bench, self.progress = calrig, cell, bench, progress
        self.proc = calrig.procedure
        self.tare = 0.0
        self.stiffness = 0.0

    def run(self, phase: Phase) -> tuple[PhaseData, NDArray[np.float64]]:
        data = self.bench.drive(phase)
        check_reference(data, self.calrig.reference_full_scale)
        return data, strain(data, self.calrig.amplifier, self.tare)

    def take_tare(self) -> None:
        data = self.bench.drive(tare_phase(self.bench.rate))
        self.tare = float(np.mean(data.ratio))

    def check(self) -> tuple[float, ...]:
        p = self.proc
        phase = cycles_phase("check", "check", p.check_cycles, self.bench.rate, dwell_each=True)
        data, eps = self.run(phase)
        self.stiffness = provisional_stiffness(eps, data.reference, p.unloaded_below, self.cell)
        offs = zero_offsets(eps, data.reference, self.stiffness, p.unloaded_below)
        _unloaded(offs, phase.name)
        _say(
            self.progress,
            f"{self.cell} step 1/5 zero-return check: offsets after "
            f"{p.check_cycles} cycles " + ", ".join(f"{o:+.1f}" for o in offs) + " N",
        )
        return tuple(float(o) for o in offs)

    def shakedown(self, first_offset: float) -> tuple[tuple[int, float], ...]:
        p = self.proc
        done, offset = 0, first_offset
        out: list[tuple[int, float]] = []
        while abs(offset) >= p.zero_return_tolerance:
            if done >= p.max_shakedown_cycles:
                raise CalibrationError(
                    f"cell {self.cell} does not return to zero: offset {offset:+.1f} N after "
                    f"{done} shakedown cycles (tolerance {p.zero_return_tolerance:g} N); "
                    "a cell that does not return to zero cannot be used (Kat 2012, App. A.1)"
                )
            n = min(p.shakedown_batch, p.max_shakedown_cycles - done)
            name = f"shakedown-{len(out) + 1}"
            data, eps = self.run(
                cycles_phase(name, "shakedown", n, self.bench.rate, dwell_each=False)
            )
            # one offset per cycle (the sine touches zero force at the top of every cycle); the
            # last, over the closing dwell, decides
            offs = zero_offsets(eps, data.reference, self.stiffness, p.unloaded_below)
            _unloaded(offs, name)
            offset = float(offs[-1])
            out += [(done + n - len(offs) + 1 + k, float(o)) for k, o in enumerate(offs)]
            done += n
            _say(
                self.progress,
                f"{self.cell} step 2/5 shakedown: {done} cycles, zero offset "
                f"{offset:+.2f} N (tolerance {p.zero_return_tolerance:g} N)",
            )
        if not out:
            _say(
                self.progress,
                f"{self.cell} step 2/5 shakedown: not needed (offset {offset:+.2f} N)",
            )
        return tuple(out)

    def calibrate(self, name: str) -> tuple[PhaseData, NDArray[np.float64]]:
        history = self.calrig.procedure.history
        data, eps = self.run(calibration_phase(self.bench.rate, name, history))
        provisional_stiffness(eps, data.reference, self.proc.unloaded_below, self.cell)
        return data, eps


def _unloaded(offsets: NDArray[np.float64], phase: str) -> None:
    """Refuse a phase with no unloaded interval after a loaded one (no zero return to read)."""
    if offsets.size == 0:
        raise CalibrationError(
            f"phase {phase}: the reference never returned to unloaded after the load: the rig "
            "did not follow the force history (an actuator that lags or holds, a slow link)"
        )


def _fits(
    eps: NDArray[np.float64], ref: NDArray[np.float64], area: float
) -> tuple[ModulusFit, ModulusFit]:
    return (
        fit_youngs_modulus(eps, ref, area, "minimax"),
        fit_youngs_modulus(eps, ref, area, "lstsq"),
    )


def check_modulus(calrig: CalibrationRig, cell: str, fit: ModulusFit, force: bool) -> None:
    """Refuse an E outside the rig's plausible range (unless forced) or a negative one."""
    e = fit.youngs_modulus
    lo, hi = calrig.procedure.modulus_range
    if e <= 0:
        raise CalibrationError(f"cell {cell}: E = {e / 1e9:.1f} GPa: reversed polarity")
    if not lo <= e <= hi and not force:
        raise CalibrationError(
            f"cell {cell}: E = {e / 1e9:.2f} GPa is outside {lo / 1e9:g}-{hi / 1e9:g} GPa, "
            "implausible for steel (wrong area, gauge factor or cell?); --force accepts it"
        )


def dwell_readings(
    data: PhaseData, eps: NDArray[np.float64], stiffness: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Levels and mean cell force on the way out and back of the calibration history's
    compression dwells (the last half of each dwell), for ISO 376-style statistics."""
    runs = [
        r for r in dwell_runs(data.phase.command, round(data.phase.command.size / 400)) if r[2] < 0
    ]
    deepest = min(r[2] for r in runs)
    i_peak = next(i for i, r in enumerate(runs) if r[2] == deepest)
    out = {r[2]: float(np.mean(eps[(r[0] + r[1]) // 2 : r[1]])) * stiffness for r in runs[:i_peak]}
    back = {}
    for r in runs[i_peak + 1 :]:
        if r[2] in out and r[2] not in back:
            back[r[2]] = float(np.mean(eps[(r[0] + r[1]) // 2 : r[1]])) * stiffness
    levels = np.array(sorted(back, reverse=True))
    return levels, np.array([out[v] for v in levels]), np.array([back[v] for v in levels])


def _iso(
    runs: list[tuple[PhaseData, NDArray[np.float64]]], stiffness: float, zero: tuple[float, float]
) -> Iso376:
    readings = [dwell_readings(d, e, stiffness) for d, e in runs]
    levels = readings[0][0]
    return iso376_statistics(
        levels,
        np.stack([r[1] for r in readings]),
        np.stack([r[2] for r in readings]),
        zero_before=zero[0],
        zero_after=zero[1],
    )


def _checks_text(r: CalibrationResult) -> str:
    """Step 4's line: the minimax fit's errors, the hysteresis and the zero return."""
    m = r.minimax
    return (
        f"{r.cell} step 4/5 checks: max error {m.max_error:.1f} N "
        f"({r.percent_of_full_scale(m.max_error):.3f} % FS), rms "
        f"{m.rms_error:.1f} N, hysteresis {r.hysteresis:.1f} N, zero return "
        f"{r.zero_return:+.2f} N"
    )


def run_procedure(
    calrig: CalibrationRig,
    cell: str,
    bench: PhaseSource,
    area: float,
    *,
    area_source: str = "calibration record",
    force: bool = False,
    repeat: int = 1,
    progress: Progress | None = None,
) -> tuple[CalibrationResult, CalibrationData]:
    """Steps 1-4 on ``bench``; raises :class:`CalibrationError` on any refusal.

    ``repeat`` >= 2 runs the calibration history that many times (same mounting) and adds
    ISO 376-style statistics; E is fitted on the first run.
    """
    if repeat < 1:
        raise CalibrationError(f"repeat must be >= 1, got {repeat}")
    s = _Steps(calrig, cell, bench, progress)
    s.take_tare()
    check = s.check()
    steps = s.shakedown(check[-1])
    runs = [s.calibrate("calibration" if i == 0 else f"calibration-{i + 1}") for i in range(repeat)]
    data, eps = runs[0]
    ref = data.reference
    minimax, lstsq = _fits(eps, ref, area)
    _say(
        progress,
        f"{cell} step 3/5 fit: E = {minimax.youngs_modulus / 1e9:.3f} GPa (minimax), "
        f"{lstsq.youngs_modulus / 1e9:.3f} GPa (least squares)",
    )
    check_modulus(calrig, cell, minimax, force)
    cell_force = eps * minimax.youngs_modulus * area
    zero = zero_offsets(eps, ref, minimax.youngs_modulus * area, calrig.procedure.unloaded_below)
    zero_end = (0.0, float(zero[-1]) if zero.size else 0.0)
    result = CalibrationResult(
        cell=cell,
        area=area,
        area_source=area_source,
        minimax=minimax,
        lstsq=lstsq,
        full_scale=float(np.max(np.abs(ref))),
        hysteresis=hysteresis(cell_force, ref).max_abs,
        zero_return=zero_end[1],
        check_offsets=check,
        shakedown=steps,
        tare_ratio=s.tare,
        forced=force,
        tolerance=calrig.procedure.zero_return_tolerance,
        iso376=_iso(runs, minimax.youngs_modulus * area, zero_end) if repeat >= 2 else None,
        repeat_moduli=tuple(_fits(e, d.reference, area)[0].youngs_modulus for d, e in runs[1:]),
    )
    _say(progress, _checks_text(result))
    lf = eps * lstsq.youngs_modulus * area
    return result, CalibrationData(ref, eps, cell_force, lf)
