"""Values that cannot be right: each is one line naming the file, the key and what was expected.

Issue 19's review found them accepted silently: a 1 m x 1 m section with an area of 107.5 mm^2,
dimensions nested or of 1e-300 / 1e300 m, a calibration dated in the far future, a tare of 1 ns,
and ``simulation:`` naming /etc/passwd or a calibration file.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from rigdaq.cli import main
from rigdaq.config.calibration import load_calibration
from rigdaq.config.calrig import load_calibration_rig
from rigdaq.errors import ConfigError

from .conftest import edit

ROOT = Path(__file__).resolve().parents[2]
RIG = "multileaf-spring-only.yaml"


def _set(key: str, value: Any) -> Callable[[Any], None]:
    def change(d: Any) -> None:
        d[key] = value

    return change


def _refused(capsys: pytest.CaptureFixture[str], args: list[str], where: str, expected: str) -> str:
    """``rigdaq check ARGS`` exits 2 with one line ``...<where>: got ..., expected <expected>``."""
    status = main(["check", *args])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1, err
    assert f"{where}: got " in err and f"expected {expected}" in err, err
    return err


def _check_rig(lab: Path, capsys: pytest.CaptureFixture[str], where: str, expected: str) -> str:
    return _refused(capsys, [str(lab / "rigs" / RIG)], where, expected)


# -- calibration: the area agrees with the section, the dimensions are lengths a cell can have


def test_area_must_match_the_dimensions(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's case: dimensions 1 m x 1 m, area 107.54 mm^2 (L2's)."""
    edit(lab / "calibration" / "L2.yaml", _set("dimensions", ["1 m", "1 m"]))
    err = _check_rig(
        lab,
        capsys,
        "L2.yaml: area",
        "the section of its dimensions, 1000 mm x 1000 mm = 1e+06 mm^2",
    )
    assert "0.00010754 m^2" in err and "within 2%" in err  # both values and the tolerance


def test_area_off_by_more_than_the_tolerance(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """10.37 mm x 10.37 mm is 107.54 mm^2: 105 mm^2 is 2.4 % off, 106 mm^2 is 1.4 % off."""
    cal = lab / "calibration" / "L2.yaml"
    edit(cal, _set("area", "105 mm^2"))
    _check_rig(lab, capsys, "L2.yaml: area", "the section of its dimensions, 10.37 mm x 10.37 mm")
    edit(cal, _set("area", "106 mm^2"))
    assert load_calibration(cal).area == pytest.approx(106e-6)


@pytest.mark.parametrize(
    ("dims", "key"),
    [
        ([["10.37 mm", "10.37 mm"]], "dimensions"),
        ([["10.37 mm"], ["10.37 mm"]], "dimensions"),
        (["10.37 mm", "10.37 mm", "10.37 mm"], "dimensions"),
        ("10.37 mm", "dimensions"),
        ([1e-300, 1e-300], "dimensions[0]"),
        (["1e300 m", "10.37 mm"], "dimensions[0]"),
        (["10.37 mm", "0.05 mm"], "dimensions[1]"),
        (["10.37 mm", "2 m"], "dimensions[1]"),
        (["10.37 mm", "-10.37 mm"], "dimensions[1]"),
    ],
    ids=[
        "nested",
        "nested-pairs",
        "three",
        "scalar",
        "1e-300",
        "1e300-m",
        "0.05-mm",
        "2-m",
        "negative",
    ],
)
def test_dimensions_are_two_plausible_lengths(
    lab: Path, capsys: pytest.CaptureFixture[str], dims: Any, key: str
) -> None:
    edit(lab / "calibration" / "L2.yaml", _set("dimensions", dims))
    expected = "a length in [0.0001, 1] m"
    if key == "dimensions":
        expected = "a list of 2 lengths, each in [0.0001, 1] m"
    _check_rig(lab, capsys, f"L2.yaml: {key}", expected)


# -- calibration dates: not from the future


def test_calibration_from_the_future_is_refused(
    lab: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    edit(lab / "calibration" / "L4.yaml", _set("date", "9999-12-31"))
    tomorrow = dt.datetime.now(dt.UTC).date() + dt.timedelta(days=1)
    err = _check_rig(lab, capsys, "L4.yaml: date", f"a date not later than {tomorrow.isoformat()}")
    assert "got '9999-12-31'" in err


def test_history_from_the_future_is_refused(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    later = dt.datetime.now(dt.UTC).date() + dt.timedelta(days=30)
    entry = {
        "date": later.isoformat(),
        "youngs_modulus": "211 GPa",
        "area": "96.04 mm^2",
        "method": "minimax",
        "source": "s",
    }
    edit(lab / "calibration" / "L4.yaml", _set("history", [entry]))
    _check_rig(lab, capsys, "L4.yaml: history[0].date", "a date not later than")


def test_calibration_of_today_is_accepted(lab: Path) -> None:
    cal = lab / "calibration" / "L4.yaml"
    today = dt.datetime.now(dt.UTC).date()
    edit(cal, _set("date", today.isoformat()))
    assert load_calibration(cal).date == today.isoformat()


# -- sequences: a tare of a few samples at least


def test_tare_of_a_nanosecond_is_refused(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = edit(
        lab / "rigs" / "sequences" / "demo.yaml",
        lambda d: d["steps"].__setitem__(0, {"tare": {"duration": "1e-9 s"}}),
    )
    rig = str(lab / "rigs" / RIG)
    err = _refused(
        capsys,
        [rig, "--sequence", str(seq)],
        "demo.yaml: steps[0].tare.duration",
        "a tare of at least 0.02 s (10 samples at the rig's 500 Hz",
    )
    assert "1e-09 s" in err


def test_tare_of_ten_samples_is_accepted(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = edit(
        lab / "rigs" / "sequences" / "demo.yaml",
        lambda d: d["steps"].__setitem__(0, {"tare": {"duration": "20 ms"}}),
    )
    assert main(["check", str(lab / "rigs" / RIG), "--sequence", str(seq)]) == 0
    capsys.readouterr()


# -- simulation files: the file named must be one


@pytest.mark.parametrize("what", ["passwd", "calibration", "calsim", "empty"])
def test_simulation_must_be_a_simulation_file(
    lab: Path, capsys: pytest.CaptureFixture[str], what: str
) -> None:
    named = {
        "passwd": str(lab / "passwd"),
        "calibration": "../calibration/L2.yaml",
        "calsim": "sim/calibration.sim.yaml",
        "empty": str(lab / "empty.yaml"),
    }[what]
    (lab / "passwd").write_text(
        "root:x:0:0:root:/root:/bin/bash\nbin:x:1:1:bin:/bin:/sbin/nologin\n"
    )
    (lab / "empty.yaml").write_text("")
    edit(lab / "rigs" / RIG, _set("simulation", named))
    err = _check_rig(lab, capsys, f"{RIG}: simulation", "a simulation file (rigs/sim/*.sim.yaml")
    assert "is not one (" in err


def test_simulation_as_etc_passwd_is_refused(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not Path("/etc/passwd").is_file():
        pytest.skip("no /etc/passwd here")
    edit(lab / "rigs" / RIG, _set("simulation", "/etc/passwd"))
    _check_rig(lab, capsys, f"{RIG}: simulation", "a simulation file")


def test_calibration_rig_simulation_must_be_a_calsim_file(lab: Path) -> None:
    rig = edit(lab / "rigs" / "calibration.yaml", _set("simulation", "sim/multileaf.sim.yaml"))
    with pytest.raises(ConfigError) as err:
        load_calibration_rig(rig)
    assert err.value.key == "simulation" and err.value.file.endswith("calibration.yaml")
    assert err.value.expected.startswith("a calibration-rig simulation file")
    assert "rigdaq" in err.value.expected  # where it failed: no schema tag calsim/1


# -- every shipped file is still accepted


def test_shipped_files_are_accepted(capsys: pytest.CaptureFixture[str]) -> None:
    for cal in sorted((ROOT / "calibration").glob("*.yaml")):
        rec = load_calibration(cal)
        if rec.dimensions is not None:
            assert rec.area == pytest.approx(rec.dimensions[0] * rec.dimensions[1], rel=0.005)
    assert load_calibration_rig(ROOT / "rigs" / "calibration.yaml").simulation is not None
    for rig in sorted((ROOT / "rigs").glob("*-*.yaml")):
        assert main(["check", str(rig)]) == 0, capsys.readouterr().err
    capsys.readouterr()
