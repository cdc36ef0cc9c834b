"""The five steps on the virtual calibration rig: recovery of E, the record and its history,
the recorded run, the offline fit, and every refusal (before any record is written)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.calibrate.cell import calibrate_cell
from rigdaq.calibrate.phases import dwell_runs
from rigdaq.calibrate.session import PHASE_EVENT
from rigdaq.config.calibration import load_calibration
from rigdaq.errors import CalibrationError, RecordingError
from rigdaq.loadcell.calstats import NOT_ACCREDITED
from rigdaq.record.mcap_reader import read_events, read_metadata
from rigdaq.report.calibration_report import write_report
from rigdaq.sim.calbench import virtual_bench


def _cal(calrig, cell, cal_dir, out, truth, fault=None, **kw):
    bench = virtual_bench(calrig, cell, truth, fault=fault)
    return calibrate_cell(
        calrig, cell, bench, calibration_dir=cal_dir, out=out, report=write_report, **kw
    )


def _runs(out: Path) -> list[Path]:
    return sorted(out.iterdir()) if out.exists() else []


@pytest.fixture(scope="module")
def done(tmp_path_factory, fast_calrig, fast_truth):
    """One full calibration of L2 (E = 192 GPa, Table A.3), kept for several tests."""
    import shutil

    from .conftest import ROOT

    tmp = tmp_path_factory.mktemp("done")
    shutil.copytree(ROOT / "calibration", tmp / "calibration")
    lines: list[str] = []
    o = calibrate_cell(
        fast_calrig,
        "L2",
        virtual_bench(fast_calrig, "L2", fast_truth),
        calibration_dir=tmp / "calibration",
        out=tmp / "rec",
        progress=lines.append,
        report=write_report,
    )
    return o, tmp, lines


def test_recovers_table_a3_modulus(done) -> None:
    o, _, _ = done
    assert o.result.youngs_modulus == pytest.approx(192.0e9, rel=2e-3)
    assert o.result.lstsq.youngs_modulus == pytest.approx(192.0e9, rel=2e-3)
    assert o.result.minimax.max_error < 0.1 * o.result.full_scale / 100 * 10
    assert o.result.full_scale == pytest.approx(39639.0, rel=1e-3)
    assert abs(o.result.zero_return) < 5.0


def test_record_written_with_history(done) -> None:
    o, tmp, _ = done
    rec = load_calibration(tmp / "calibration" / "L2.yaml")
    assert rec.youngs_modulus == pytest.approx(o.result.youngs_modulus, rel=1e-9)
    assert rec.area == 0.00010754
    assert rec.history[-1].youngs_modulus == 192.0e9
    assert rec.history[-1].source.startswith("Kat (2012)")
    assert o.written
    assert o.change.old_modulus == 192.0e9
    assert "E 192.000 GPa ->" in o.change.describe()
    assert "E*A changes by" in o.change.describe()


def test_progress_each_step(done) -> None:
    _, _, lines = done
    text = "\n".join(lines)
    for step in ("step 1/5", "step 2/5", "step 3/5", "step 4/5", "step 5/5"):
        assert step in text
    assert "shakedown" in text


def test_run_recorded_like_any_other(done) -> None:
    o, _, _ = done
    assert o.run is not None
    files = {p.name for p in o.run.iterdir()}
    assert {
        "run.mcap",
        "calibration.npz",
        "report.md",
        "calibration.png",
        "calibration_error.png",
        "shakedown.png",
    } <= files
    ev = read_events(o.run / "run.mcap")
    phases = [e["data"]["name"] for e in ev if e["kind"] == PHASE_EVENT]
    assert phases[:2] == ["tare", "check"]
    assert phases[-1] == "calibration"
    assert any(p.startswith("shakedown-") for p in phases)
    meta = read_metadata(o.run / "run.mcap")
    assert meta["session"]["cell"] == "L2"
    assert "calrig/1" in meta["calrig"]["yaml"]
    with np.load(o.run / "calibration.npz") as z:
        assert float(z["youngs_modulus"]) == o.result.youngs_modulus
        assert z["reference"].shape == z["strain"].shape


def test_report_is_certificate_like(done) -> None:
    o, _, _ = done
    text = o.report.read_text()
    for item in (
        "cell L2",
        "reference cell",
        "date",
        "area A",
        "E (minimax)",
        "E*A",
        "max error",
        "rms error",
        "% of full scale",
        "hysteresis",
        "zero return",
        "shakedown cycles",
        "not an accredited",
    ):
        assert item in text


def test_offline_fit_from_recording(done, fast_calrig) -> None:
    o, tmp, _ = done
    out = calibrate_cell(
        fast_calrig, "L2", calibration_dir=tmp / "calibration", from_run=o.run, dry_run=True
    )
    assert out.result.youngs_modulus == o.result.youngs_modulus
    assert out.result.shakedown == o.result.shakedown
    assert not out.written
    with pytest.raises(CalibrationError, match="not L4"):
        calibrate_cell(fast_calrig, "L4", calibration_dir=tmp / "calibration", from_run=o.run)


def test_dry_run_writes_nothing(fast_calrig, fast_truth, cal_dir, tmp_path) -> None:
    before = (cal_dir / "L5.yaml").read_bytes()
    o = _cal(fast_calrig, "L5", cal_dir, tmp_path / "rec", fast_truth, dry_run=True)
    assert not o.written and o.run is None
    assert (cal_dir / "L5.yaml").read_bytes() == before
    assert _runs(tmp_path / "rec") == []
    assert o.result.youngs_modulus == pytest.approx(211.34e9, rel=2e-3)


def test_never_returns_to_zero_is_refused(fast_calrig, fast_truth, cal_dir, tmp_path) -> None:
    stuck = replace(fast_truth, offset_decay_cycles=1e12)
    calrig = replace(fast_calrig, procedure=replace(fast_calrig.procedure, max_shakedown_cycles=20))
    before = (cal_dir / "L4.yaml").read_bytes()
    with pytest.raises(CalibrationError, match=r"does not return to zero.*20 shakedown cycles"):
        _cal(calrig, "L4", cal_dir, tmp_path / "rec", stuck)
    assert (cal_dir / "L4.yaml").read_bytes() == before
    (run,) = _runs(tmp_path / "rec")
    assert any(e["kind"] == "abort" for e in read_events(run / "run.mcap"))


@pytest.mark.parametrize(
    ("fault", "message"),
    [("disconnected", "disconnected"), ("reversed", "reversed polarity")],
)
def test_bad_wiring_is_refused(fast_calrig, fast_truth, cal_dir, tmp_path, fault, message) -> None:
    before = (cal_dir / "L6.yaml").read_bytes()
    with pytest.raises(CalibrationError, match=message):
        _cal(fast_calrig, "L6", cal_dir, tmp_path / "rec", fast_truth, fault=fault)
    assert (cal_dir / "L6.yaml").read_bytes() == before


def test_unknown_cell_refused_before_a_run(fast_calrig, fast_truth, cal_dir, tmp_path) -> None:
    simulated = replace(fast_truth, cells={**fast_truth.cells, "L99": fast_truth.cells["L4"]})
    with pytest.raises(CalibrationError, match=r"unknown cell 'L99'.*known cells: L1, L10"):
        _cal(fast_calrig, "L99", cal_dir, tmp_path / "rec", simulated)  # a bench, but no record
    assert _runs(tmp_path / "rec") == []
    with pytest.raises(CalibrationError, match=r"unknown cell 'L99': not simulated"):
        _cal(fast_calrig, "L99", cal_dir, tmp_path / "rec", fast_truth)
    with pytest.raises(CalibrationError, match="no bench and no recorded run"):
        calibrate_cell(fast_calrig, "L4", calibration_dir=cal_dir, out=tmp_path / "rec")
    assert _runs(tmp_path / "rec") == []


def test_reference_full_scale_too_small_refused_up_front(
    fast_calrig, fast_truth, cal_dir, tmp_path
) -> None:
    small = replace(fast_calrig, reference_full_scale=30e3)
    with pytest.raises(CalibrationError, match="beyond the reference cell's full scale"):
        _cal(small, "L7", cal_dir, tmp_path / "rec", fast_truth)
    assert _runs(tmp_path / "rec") == []


def test_reference_saturating_in_the_run_refused(fast_calrig, fast_truth, cal_dir, tmp_path):
    sat = replace(fast_truth, reference_full_scale=30e3)
    before = (cal_dir / "L7.yaml").read_bytes()
    with pytest.raises(CalibrationError, match="reference cell saturates"):
        _cal(fast_calrig, "L7", cal_dir, tmp_path / "rec", sat)
    assert (cal_dir / "L7.yaml").read_bytes() == before


def test_implausible_modulus_refused_unless_forced(fast_calrig, fast_truth, cal_dir, tmp_path):
    soft = replace(fast_truth, cells={**fast_truth.cells, "L8": (120e9, 0.00009496)})
    before = (cal_dir / "L8.yaml").read_bytes()
    with pytest.raises(CalibrationError, match=r"outside 150-250 GPa.*--force"):
        _cal(fast_calrig, "L8", cal_dir, tmp_path / "rec", soft)
    assert (cal_dir / "L8.yaml").read_bytes() == before
    o = _cal(fast_calrig, "L8", cal_dir, tmp_path / "rec", soft, force=True)
    assert o.result.youngs_modulus == pytest.approx(120e9, rel=2e-3)
    assert "--force" in yaml.safe_load((cal_dir / "L8.yaml").read_text())["note"]


def test_repeated_runs_give_iso376_statistics(fast_calrig, fast_truth, cal_dir, tmp_path):
    o = _cal(fast_calrig, "L9", cal_dir, tmp_path / "rec", fast_truth, repeat=2)
    iso = o.result.iso376
    assert iso is not None and iso.note == NOT_ACCREDITED
    np.testing.assert_allclose(iso.forces, [-9909.75, -19819.5, -29729.25])
    assert np.all(iso.repeatability < 0.1)  # percent: noise only
    assert np.all(np.abs(iso.reversibility) < 0.1)
    assert len(o.result.repeat_moduli) == 1
    assert NOT_ACCREDITED in yaml.safe_load((cal_dir / "L9.yaml").read_text())["note"]
    assert "ISO 376-style" in o.report.read_text()


@settings(max_examples=100, deadline=None)
@given(
    levels=st.lists(st.integers(-3, 3), min_size=1, max_size=40),
    min_samples=st.integers(1, 5),
)
def test_dwell_runs_are_the_constant_runs(levels, min_samples) -> None:
    c = np.repeat(np.array(levels, float), 3)
    runs = dwell_runs(c, min_samples)
    for a, b, v in runs:
        assert b - a >= min_samples and np.all(c[a:b] == v)
        assert (a == 0 or c[a - 1] != v) and (b == c.size or c[b] != v)
    covered = sum(b - a for a, b, _ in dwell_runs(c, 1))
    assert covered == c.size


def test_from_a_run_that_is_not_a_calibration(fast_calrig, cal_dir, tmp_path) -> None:
    from rigdaq.calibrate.session import finish_recording
    from rigdaq.record.mcap_writer import FrameRecorder
    from rigdaq.record.run import new_run

    rd = new_run(tmp_path / "rec")
    finish_recording(rd, FrameRecorder(rd.mcap_partial, buses=("cal",)), None)
    with pytest.raises(RecordingError, match="not a calibration run"):
        calibrate_cell(fast_calrig, "L4", calibration_dir=cal_dir, from_run=rd.path)
    with pytest.raises(RecordingError, match="not a run directory"):
        calibrate_cell(fast_calrig, "L4", calibration_dir=cal_dir, from_run=tmp_path)


def test_a_rig_that_never_unloads_is_refused_not_a_traceback(fast_calrig) -> None:
    from rigdaq.calibrate.phases import PhaseData
    from rigdaq.calibrate.procedure import run_procedure

    class Lagging:
        """A bench whose chain stays loaded after the first load (an actuator that holds)."""

        rate = fast_calrig.can.sample_rate

        def drive(self, phase):
            n = phase.command.size
            ref = np.minimum.accumulate(phase.command)  # never comes back from its peak
            ratio = ref * 4.0e-9
            return PhaseData(phase, np.arange(n), ratio, ref, np.zeros(n, bool))

    with pytest.raises(CalibrationError, match="never returned to unloaded"):
        run_procedure(fast_calrig, "L4", Lagging(), 9.6e-5)
