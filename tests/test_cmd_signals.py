"""``rigdaq signals list|plot|export`` against the real library, files in a temporary folder."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from rigdaq import cli
from rigdaq.commands import signals
from rigdaq.errors import ConfigError, RigdaqError, SignalError
from rigdaq.signals import make_signal

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "rigs" / "signals.yaml"

GOLDEN_ROWS = """\
name         kind      duration        min        max  description
1            blocks     112.0 s  -40.00 mm   +2.00 mm  0.25 Hz blocks nesting in an outer loop -40..+2 mm (in-service)
1m           blocks     112.0 s  -40.00 mm   +0.00 mm  modified signal 1, never extends: outer loop -40..-1 mm (spring only)
1m-short     blocks      36.0 s  -40.00 mm   +0.00 mm  modified signal 1 shortened for demos: outer, inner and offset loop
2            blocks     112.0 s  -40.00 mm   +0.00 mm  0.25 Hz static-load steps, 5.5 mm amplitude, outer loop -40..-3 mm
3            random     600.0 s  -39.71 mm   +0.00 mm  band-limited random 0.6 Hz, compression only, rms 19.2 mm
3-short      random      60.0 s  -44.73 mm   +0.00 mm  signal 3 shortened to 60 s for demos (same bandwidth, rms and sign)
4            random     600.0 s  -52.66 mm  +33.13 mm  band-limited random 0.6 Hz, compression and extension, rms 16.9 mm
5            random     600.0 s   +0.00 mm  +41.44 mm  band-limited random 0.6 Hz, extension only, rms 23 mm
sine-0.05    sine       100.0 s  -33.00 mm   +0.00 mm  constant-amplitude sine 0.05 Hz, -19 +- 14 mm
sine-0.5     sine        28.0 s  -33.00 mm   +0.00 mm  constant-amplitude sine 0.5 Hz, -19 +- 14 mm
sweep        sweep      340.0 s  -24.00 mm   +0.00 mm  logarithmic sine sweep 0.05 -> 4 Hz, -19 +- 5 mm
shakedown    sine       140.0 s  -44.60 kN   +0.00 kN  cell shakedown: 22,300 N about -22,300 N at 0.5 Hz, 70 cycles
calibration  history    174.5 s  -39.64 kN  +19.82 kN  cell calibration: -39,639 N to +19,819.6 N, reversals and dwells
"""  # noqa: E501


def run(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="rigdaq")
    signals.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["signals", *argv])
    return int(args.func(args))


def test_list_prints_every_signal_with_its_extremes(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ROOT)
    assert run(["list"]) == 0
    out = capsys.readouterr().out
    header = "signal library rigs/signals.yaml, version 1, 13 signals (extremes at 200 Hz)\n"
    assert out == header + GOLDEN_ROWS


def test_list_falls_back_to_the_built_in_library(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)
    assert run(["list"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("signal library <built-in signal library>, version 1")
    assert out.endswith(GOLDEN_ROWS)


def test_plot_writes_a_png_and_never_overwrites(tmp_path: Path) -> None:
    out = tmp_path / "s1.png"
    assert run(["plot", "1", "--out", str(out), "--library", str(LIBRARY), "--rate", "20"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out.write_bytes(b"keep")
    with pytest.raises(RigdaqError, match="refusing to overwrite"):
        run(["plot", "1", "--out", str(out), "--rate", "20"])
    assert out.read_bytes() == b"keep"
    assert run(["plot", "shakedown", "--out", str(out), "--rate", "20", "--force"]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_export_csv_holds_the_signal(tmp_path: Path) -> None:
    out = tmp_path / "s3.csv"
    assert run(["export", "3", "--format", "csv", "--out", str(out), "--rate", "10"]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "time_s,displacement_m"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    t, x = make_signal("3", 10.0)
    np.testing.assert_allclose(data[:, 0], t, rtol=1e-10)
    np.testing.assert_allclose(data[:, 1], x, rtol=1e-9, atol=1e-15)


def test_export_hdf5_has_units_and_the_definition(tmp_path: Path) -> None:
    out = tmp_path / "cal.h5"
    argv = ["export", "calibration", "--format", "hdf5", "--out", str(out), "--rate", "50"]
    assert run([*argv, "--library", str(LIBRARY)]) == 0
    t, f = make_signal("calibration", 50.0)
    with h5py.File(out, "r") as fh:
        assert fh["time"].attrs["units"] == "s"
        assert fh["force"].attrs["units"] == "N"
        assert fh["force"].compression == "gzip" and fh["force"].shuffle
        np.testing.assert_array_equal(fh["time"][()], t)
        np.testing.assert_array_equal(fh["force"][()], f)
        assert fh.attrs["sample_rate"] == 50.0 and fh.attrs["library_version"] == 1
        definition = yaml.safe_load(LIBRARY.read_text())["signals"]["calibration"]
        assert json.loads(fh.attrs["definition"]) == definition
        assert fh.attrs["sign_convention"] == "compression negative"


@pytest.mark.parametrize("fmt", ["csv", "hdf5"])
def test_export_refuses_to_overwrite_unless_forced(tmp_path: Path, fmt: str) -> None:
    out = tmp_path / f"drive.{fmt}"
    out.write_bytes(b"previous run")
    argv = ["export", "sine-0.5", "--format", fmt, "--out", str(out), "--rate", "20"]
    with pytest.raises(RigdaqError, match=r"exists; refusing to overwrite it \(use --force\)"):
        run(argv)
    assert out.read_bytes() == b"previous run"
    assert run([*argv, "--force"]) == 0
    assert out.read_bytes() != b"previous run"


def test_export_seed_changes_a_random_signal(tmp_path: Path) -> None:
    for seed in ("1", "2"):
        argv = ["export", "5", "--format", "csv", "--rate", "5", "--seed", seed]
        run([*argv, "--out", str(tmp_path / f"{seed}.csv")])
    one = np.loadtxt(tmp_path / "1.csv", delimiter=",", skiprows=1)
    two = np.loadtxt(tmp_path / "2.csv", delimiter=",", skiprows=1)
    assert np.abs(one[:, 1] - two[:, 1]).max() > 1e-3


def test_unknown_signal_and_bad_library_files(tmp_path: Path) -> None:
    with pytest.raises(SignalError, match="no signal 'nine'"):
        run(["plot", "nine", "--out", str(tmp_path / "x.png")])
    bad = tmp_path / "signals.yaml"
    bad.write_text("version: 1\nsample_rate: 200.0\nsignals: {'1': {kind: blocks}}\n")
    with pytest.raises(ConfigError, match=f"{bad}: signals.1"):
        run(["list", "--library", str(bad)])
    with pytest.raises(ConfigError, match="readable"):
        run(["list", "--library", str(tmp_path / "missing.yaml")])
    bad.write_text("version: [1\n")
    with pytest.raises(ConfigError, match="valid YAML"):
        run(["list", "--library", str(bad)])


@pytest.mark.skipif("signals" not in cli.COMMANDS, reason="rigdaq.cli does not list signals yet")
def test_cli_prints_a_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.csv"
    out.write_text("")
    argv = ["signals", "export", "1", "--format", "csv", "--out", str(out)]
    assert cli.main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.skipif(shutil.which("h5dump") is None, reason="h5dump (Debian hdf5-tools) missing")
def test_hdf5_drive_file_reads_with_h5dump(tmp_path: Path) -> None:
    out = tmp_path / "s1.h5"
    run(["export", "1", "--format", "hdf5", "--out", str(out), "--rate", "5"])
    dump = subprocess.run(
        ["h5dump", "-a", "/displacement/units", str(out)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert '"m"' in dump
    data = subprocess.run(
        ["h5dump", "-d", "/displacement", "-m", "%.6g", str(out)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "-0.04" in data
