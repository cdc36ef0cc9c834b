"""`fit` and `report` of a run with no samples: one line, exit 2, no numpy RuntimeWarning.

The run is a real import (``rigdaq import``) of a candump log whose two frames are not the
rig's, so the run holds 0 samples (issue 19, G: numpy's "Mean of empty slice" came first).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from rigdaq.analysis.fit import fit_epls
from rigdaq.cli import main
from rigdaq.errors import CalibrationError, SignalError
from rigdaq.report.run_data import load_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def empty_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    log = tmp_path / "tiny.log"
    log.write_text("(1600000000.000000) vcan0 123#00\n(1600000000.100000) vcan0 124#0011\n")
    rig = ROOT / "rigs" / "multileaf-spring-only.yaml"
    out = tmp_path / "rec"
    status = main(["import", str(log), "--rig", str(rig), "--out", str(out)])
    printed = capsys.readouterr()
    if status not in (0, 3):  # an import that refuses such a log leaves no run to fit
        pytest.skip(f"import refused the log: {printed.err.strip()}")
    assert "0 samples" in printed.out
    (run,) = out.iterdir()
    return run


@pytest.mark.parametrize("command", ["fit", "report"])
def test_fit_and_report_of_an_empty_run_say_so_in_one_line(
    empty_run: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would escape as an exception
        status = main([command, str(empty_run)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1, err
    assert f"no samples to fit in {empty_run}" in err and "holds 0 samples" in err
    assert "Warning" not in err


def test_load_run_refuses_an_empty_run_before_any_numerics(empty_run: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SignalError, match="no samples to fit in"):
            load_run(empty_run)


@pytest.mark.parametrize("n", [0, 2, 5, 20, 200])
def test_fit_of_an_empty_or_tiny_history_raises_no_runtime_warning(n: int) -> None:
    """Too short a history is a RigdaqError, never a numpy warning (0/0 of an empty slope)."""
    x = np.linspace(0.0, -0.01, n)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises((SignalError, CalibrationError)) as err:
            fit_epls(x, 1.0e6 * x)
    assert n > 0 or str(err.value) == "no samples to fit"
