"""Hostile and absurd configuration: each is one clean refusal (exit 2), in `check` as in `run`.

The cases are the ones a mutation campaign of the shipped files found (tracebacks, hangs,
silent acceptance); each must now be a one-line error naming the file and key.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from rigdaq.cli import main

from .conftest import edit

ROOT = Path(__file__).resolve().parents[2]


def _check(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    status = main(["check", *args])
    cap = capsys.readouterr()
    if status == 2:
        assert len(cap.err.strip().splitlines()) == 1, cap.err
    return status, cap.err + cap.out


def _set(*keys: str, value: Any) -> Callable[[Any], None]:
    def change(d: Any) -> None:
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return change


RIG_CASES = {
    "bitrate below 1 bit/s": (_set("can", "buses", "rig", "bitrate", value="0.5 bit/s"), "bitrate"),
    "sample rate 1e-6 Hz": (_set("can", "sample_rate", value=1e-6), "sample_rate"),
    "setpoint rate not a divisor": (_set("can", "setpoint", "rate", value="300 Hz"), "divisor"),
    "interface bogus": (_set("can", "buses", "rig", "interface", value="bogus"), "socketcan"),
    "bridge bogus": (_set("amplifier", "bridge", value="bogus"), "full-poisson"),
    "gauge factor 1e-9": (_set("amplifier", "gauge_factor", value=1e-9), "gauge_factor"),
    "stroke of 80 m": (_set("limits", "stroke", value=["-80 m", "2 mm"]), "stroke[0]"),
    "a 5 km hanger": (_set("hangers", value={"front": "5000 m", "rear": "478 mm"}), "front"),
    "400-digit integer": (_set("limits", "cell_force", value=10**400), "cell_force"),
    "1e300 N": (_set("limits", "cell_force", value="1e300 N"), "cell_force"),
    "no CAN channel for a cell": (
        lambda d: d["can"]["channels"].pop("L3"),
        "a channel for cell L3",
    ),
    "two cells on one signal": (
        _set("can", "channels", "L2", value=dict(bus="rig", message="BRIDGE_F1", signal="ch_a")),
        "no other channel reads",
    ),
}


@pytest.mark.parametrize("case", sorted(RIG_CASES))
def test_rig_refusals(lab: Path, capsys: pytest.CaptureFixture[str], case: str) -> None:
    change, words = RIG_CASES[case]
    rig = edit(lab / "rigs" / "multileaf-spring-only.yaml", change)
    status, out = _check(capsys, str(rig))
    assert status == 2 and words in out and "multileaf-spring-only.yaml" in out


CAL_CASES = {
    "E of 1 Pa": ("youngs_modulus", "1 Pa", "youngs_modulus"),
    "E of 1e20 Pa": ("youngs_modulus", 1e20, "youngs_modulus"),
    "area of 1000 m^2": ("area", "1000 m^2", "area"),
    "method bogus": ("method", "bogus", "minimax, lstsq, none"),
    "impossible date": ("date", "2012-02-30", "date"),
}


@pytest.mark.parametrize("case", sorted(CAL_CASES))
def test_calibration_refusals(lab: Path, capsys: pytest.CaptureFixture[str], case: str) -> None:
    key, value, words = CAL_CASES[case]
    edit(lab / "calibration" / "L4.yaml", _set(key, value=value))
    status, out = _check(capsys, str(lab / "rigs" / "multileaf-spring-only.yaml"))
    assert status == 2 and words in out and "L4.yaml" in out


def test_unusual_value_needs_force(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    edit(lab / "calibration" / "L4.yaml", _set("youngs_modulus", value="120 GPa"))
    rig = str(lab / "rigs" / "multileaf-spring-only.yaml")
    status, out = _check(capsys, rig)
    assert status == 2 and "usually [1.5e+11, 2.5e+11] Pa (--force to use)" in out
    status, out = _check(capsys, rig, "--force")
    assert status == 0 and "warning: " in out and "L4.yaml: youngs_modulus" in out


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("a: 1\na: 2\n", "duplicate key 'a'"),
        ("[" * 100_000, "nesting deeper"),
        ("date: 2012-02-30\n", "valid YAML values"),
        ("x: " + "9" * 5000 + "\n", "valid YAML values"),
    ],
)
def test_malformed_yaml(
    lab: Path, capsys: pytest.CaptureFixture[str], text: str, words: str
) -> None:
    rig = lab / "rigs" / "bad.yaml"
    rig.write_text(text)
    status, out = _check(capsys, str(rig))
    assert status == 2 and words in out


def test_duplicate_key_in_a_shipped_rig(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = lab / "rigs" / "multileaf-spring-only.yaml"
    rig.write_text(rig.read_text().replace("limits:\n", "limits:\n  velocity: 9 m/s\n"))
    status, out = _check(capsys, str(rig))
    assert status == 2 and "duplicate key 'velocity'" in out


def test_bytes_size_and_irregular_files(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = lab / "rigs" / "multileaf-spring-only.yaml"
    bad = lab / "rigs" / "latin1.yaml"
    bad.write_bytes(rig.read_bytes().replace(b"name:", b"nam\xe9:"))
    _check_text(capsys, bad, "not UTF-8")
    big = lab / "rigs" / "big.yaml"
    big.write_text("# " + "x" * (2 << 20))
    assert "at most 1048576 bytes" in _check(capsys, str(big))[1]
    fifo = lab / "rigs" / "fifo.yaml"
    os.mkfifo(fifo)
    assert "not a regular file" in _check(capsys, str(fifo))[1]  # and it did not block
    (lab / "rigs" / "zero.dbc").symlink_to("/dev/zero")
    edit(rig, _set("can", "buses", "rig", "dbc", value="zero.dbc"))
    assert "existing DBC file (looked for '/dev/zero')" in _check(capsys, str(rig))[1]
    edit(rig, _set("can", "buses", "rig", "dbc", value="signals.yaml"))
    status, out = _check(capsys, str(rig))
    assert status == 2 and "a valid DBC file" in out


def _check_text(capsys: pytest.CaptureFixture[str], path: Path, words: str) -> str:
    status, out = _check(capsys, str(path))
    assert status == 2 and words in out
    return out


@pytest.mark.parametrize(
    ("step", "words"),
    [
        ({"dwell": {"duration": "1e300 s"}}, "at most 86400 s"),
        ({"dwell": {"duration": "1e9 s"}}, "at most 86400 s"),
        ({"signal": {"name": "1m", "repeat": 10**400}}, "repeat"),
        ({"signal": {"name": "1m", "seed": -1}}, "seed"),
        ({"signal": {"name": "no-such-signal"}}, "no-such-signal"),
        ({"ramp": {"position": "-500 mm", "duration": "5 s"}}, "stroke"),
    ],
)
def test_sequence_refusals(
    lab: Path, capsys: pytest.CaptureFixture[str], step: dict[str, Any], words: str
) -> None:
    seq = edit(lab / "rigs" / "sequences" / "demo.yaml", lambda d: d["steps"].append(step))
    rig = str(lab / "rigs" / "multileaf-spring-only.yaml")
    status, out = _check(capsys, rig, "--sequence", str(seq))
    assert status == 2 and words in out


def test_sequence_size_is_bounded(lab: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = edit(
        lab / "rigs" / "sequences" / "demo.yaml",
        lambda d: d["steps"].extend([{"dwell": {"duration": "86000 s"}}] * 2),
    )
    rig = str(lab / "rigs" / "multileaf-spring-only.yaml")
    status, out = _check(capsys, rig, "--sequence", str(seq))
    assert status == 2 and "36000000 setpoints" in out


def test_run_refuses_what_check_refuses_before_any_motion(
    lab: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = lab / "rigs" / "multileaf-spring-only.yaml"
    edit(rig, lambda d: d["can"]["channels"].pop("L3"))
    out = lab / "recordings"
    status = main(
        ["run", str(lab / "rigs" / "sequences" / "demo.yaml"), "--rig", str(rig), "--virtual",
         "--out", str(out)]
    )  # fmt: skip
    assert status == 2 and "a channel for cell L3" in capsys.readouterr().err
    assert not out.exists()  # no run was started


def test_shipped_files_pass_without_warnings(capsys: pytest.CaptureFixture[str]) -> None:
    for rig in sorted((ROOT / "rigs").glob("*-*.yaml")):
        status, out = _check(capsys, str(rig), "--sequence", str(ROOT / "rigs/sequences/demo.yaml"))
        assert status == 0 and "warning" not in out, out
