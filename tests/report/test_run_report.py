"""Fit, comparison and report of a real virtual-rig recording (made once per test session)."""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml

from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.config.truth import load_truth
from rigdaq.errors import RecordingError, SignalError
from rigdaq.report import plots
from rigdaq.report.comparison import COMPARE_HEADERS, Comparison, compare_run, comparison_markdown
from rigdaq.report.fit_report import RunFit, fit_run, fit_text, write_fit
from rigdaq.report.outputs import free_stem, write_text
from rigdaq.report.run_data import RunData, load_run, resolve_run_file, signal_window
from rigdaq.report.run_report import FIGURES, write_report
from rigdaq.sequence.runner import Runner
from rigdaq.sim.drivers import SteppedDriver

from .conftest import ROOT, SEQUENCE

TRUTH = load_truth(ROOT / "rigs" / "sim" / "multileaf.sim.yaml").spring


@pytest.fixture(scope="module")
def run(run_dir: Path) -> RunData:
    return load_run(run_dir)


@pytest.fixture(scope="module")
def nonlinear(run: RunData) -> RunFit:
    return fit_run(run, "elastic-nonlinear")


@pytest.fixture(scope="module")
def comparison(run: RunData) -> Comparison:
    return compare_run(run, train_samples=1500, train_iterations=100, repeats=2)


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_run_reads_steps_spans_and_truth(run: RunData) -> None:
    assert [s.type for s in run.steps] == ["tare", "zero-check", "signal", "zero-check"]
    signal = run.signal_steps[0]
    # 1m-short lasts 36 s at 500 Hz; the windows tile the file from its first sample.
    assert signal.stop - signal.start == pytest.approx(36 * 500, abs=2)
    assert run.steps[0].start == 0 and run.steps[-1].stop == run.t.size
    assert (run.lf, run.lr) == (0.510, 0.478)
    assert run.truth == TRUTH
    assert set(run.contact_points) == {"front", "rear"}


def test_signal_window_is_the_signal_and_finite(run: RunData) -> None:
    rows = signal_window(run)
    s = run.signal_steps[0]
    assert rows[0] == s.start and rows[-1] == s.stop - 1
    assert abs(run.x[rows[0]]) < 1e-4  # the signal starts at rest
    assert np.min(run.x[rows]) == pytest.approx(-0.040, abs=5e-4)


def test_nan_rows_are_dropped(run: RunData) -> None:
    x = run.x.copy()
    s = run.signal_steps[0]
    x[s.start + 10 : s.start + 20] = np.nan
    rows = signal_window(dataclasses.replace(run, x=x))
    assert rows.size == s.stop - s.start - 10
    assert np.isfinite(x[rows]).all()


def test_run_without_signal_steps_is_refused(run: RunData) -> None:
    only_tare = dataclasses.replace(run, steps=run.steps[:1])
    with pytest.raises(SignalError, match="no signal steps"):
        signal_window(only_tare)
    with pytest.raises(SignalError, match="no step 9"):
        signal_window(run, step=9)


def test_missing_run_file_suggests_process(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="rigdaq process"):
        resolve_run_file(tmp_path)
    with pytest.raises(RecordingError, match="no such run"):
        resolve_run_file(tmp_path / "nothing")
    bad = tmp_path / "run.h5"
    bad.write_text("not hdf5")
    with pytest.raises(RecordingError, match="not an HDF5 run file"):
        load_run(tmp_path)


def test_nonlinear_fit_recovers_the_virtual_spring(nonlinear: RunFit) -> None:
    p = nonlinear.fit.params
    for key in ("k", "kL", "kUL", "fy"):
        assert p[key] == pytest.approx(getattr(TRUTH, key), rel=0.02), key
        assert nonlinear.fit.uncertainty[key] > 0.0
    assert nonlinear.fit.rms < 50.0  # force noise is 5 N rms, peak force ~62 kN
    assert nonlinear.truth == {"k": TRUTH.k, "kL": TRUTH.kL, "kUL": TRUTH.kUL, "fy": TRUTH.fy}


def test_linear_fit_recovers_the_layered_lines(run: RunData) -> None:
    p = fit_run(run, "elastic-linear").fit.params
    assert p["kL"] == pytest.approx(TRUTH.kL, rel=0.02)
    assert p["kUL"] == pytest.approx(TRUTH.kUL, rel=0.02)


def test_fit_text_shows_fit_beside_truth(nonlinear: RunFit) -> None:
    text = fit_text(nonlinear)
    assert "| k [N/m] | " in text and "| fy [-] |" in text
    assert "4.5e+06" in text and "0.869" in text  # the true values
    for label in ("S&G M", "Russell M", "m%REm", "m%REs = 10%"):
        assert label in text


def test_write_fit_never_overwrites(nonlinear: RunFit, tmp_path: Path) -> None:
    y1, m1 = write_fit(nonlinear, tmp_path)
    assert (y1.name, m1.name) == ("fit-elastic-nonlinear.yaml", "fit-elastic-nonlinear.md")
    data = yaml.safe_load(y1.read_text())
    assert data["rigdaq"] == "fit/1" and data["model"] == "elastic-nonlinear"
    assert data["parameters"]["kL"]["value"] == nonlinear.fit.params["kL"]
    assert data["parameters"]["kL"]["truth"] == TRUTH.kL
    assert data["metrics"]["mre_level"] == 10.0
    y2, _ = write_fit(nonlinear, tmp_path)
    assert y2.name == "fit-elastic-nonlinear-1.yaml"
    y1.write_text("old")
    y3, _ = write_fit(nonlinear, tmp_path, force=True)
    assert y3 == y1 and y1.read_text() != "old"


def test_default_output_is_the_run_analysis_dir(nonlinear: RunFit) -> None:
    assert nonlinear.run.analysis_dir == nonlinear.run.run_dir / "analysis"


def test_write_text_refuses_to_replace(tmp_path: Path) -> None:
    target = write_text(tmp_path / "a.md", "one")
    with pytest.raises(RecordingError, match="--force"):
        write_text(target, "two")
    assert target.read_text() == "one"
    assert free_stem(tmp_path, "a", (".md",)) == "a-1"
    assert free_stem(tmp_path, "a", (".md",), force=True) == "a"


def test_comparison_has_every_model_and_metric(comparison: Comparison) -> None:
    names = [s.name for s in comparison.scores]
    assert names == ["elastic-linear", "elastic-nonlinear", "smooth", "nn-velocity", "nn-play"]
    md = comparison_markdown(comparison)
    header = md.splitlines()[4]
    for h in COMPARE_HEADERS:
        assert h in header
    for name in names:
        assert f"| {name} |" in md
    for s in comparison.scores:
        assert s.samples_per_second > 0 and s.seconds > 0 and s.build_seconds > 0
        assert set(s.metrics) >= {"sg_comprehensive", "russell_comprehensive", "mre_p_level"}
    by_name = {s.name: s for s in comparison.scores}
    # The virtual spring is elastic-nonlinear: that formulation fits it best.
    best = min(comparison.scores, key=lambda s: s.rms)
    assert best.name == "elastic-nonlinear"
    assert by_name["nn-play"].rms < by_name["nn-velocity"].rms


def test_report_writes_pngs_and_links_them(run: RunData, tmp_path: Path) -> None:
    report = write_report(run, out=tmp_path / "rep")
    assert set(report.figures) == set(FIGURES)
    sizes = {"loads": (1100, 1200)}
    default = (round(plots.DEFAULT_SIZE[0] * 100), round(plots.DEFAULT_SIZE[1] * 100))
    md = report.markdown.read_text()
    for key, path in report.figures.items():
        assert path.is_file() and path.stat().st_size > 5000
        assert _png_size(path) == sizes.get(key, default)
        assert f"]({path.name})" in md
    for section in ("## Steps", "## Link health", "## EPLS fit", "## Hanger forces"):
        assert section in md
    assert "| 2 | signal 1m-short | signal | done |" in md
    with pytest.raises(RecordingError, match="--force"):
        write_report(run, out=tmp_path / "rep")


def test_parabolic_elastic_linear_fit_recovers_the_virtual_spring(tmp_path: Path) -> None:
    """Issue 7: on virtual-rig data the elastic-linear fit of the parabolic spring is within
    2 % of the simulated parameters."""
    rig = load_rig(ROOT / "rigs" / "parabolic-spring-only.yaml")
    seq_path = tmp_path / "sequence.yaml"
    seq_path.write_text(SEQUENCE)
    driver = SteppedDriver(rig, channel="rigdaq-test-parabolic")
    try:
        result = Runner(rig, load_sequence(seq_path), driver, root=tmp_path / "rec").run()
    finally:
        driver.close()
    assert result.status == "success", result.reason
    truth = load_truth(ROOT / "rigs" / "sim" / "parabolic.sim.yaml").spring
    fit = fit_run(load_run(result.run.path), "elastic-linear").fit
    for key in ("k", "kL", "kUL"):
        assert fit.params[key] == pytest.approx(getattr(truth, key), rel=0.02), key
