"""``rigdaq export``: MDF4 (bus logging + processed channels), CSV and Parquet, each read back
in another process by asammdf or pyarrow and compared value by value with the run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from rigdaq.canmodel.frames import Frames
from rigdaq.cli import main
from rigdaq.interchange.channels import open_columns
from rigdaq.record.mcap_reader import McapRunReader

HERE = Path(__file__).resolve().parent


def read_back(*args: str) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, str(HERE / "read_back.py"), *args],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def columns(run: Path) -> dict[str, tuple[str, np.ndarray]]:
    """Every processed column of the run's HDF5: name -> (unit, values)."""
    f, cols = open_columns(run / "run.h5")
    with f:
        block = next(cols.blocks(rows=cols.rows))
        return {c.name: (c.unit, block[c.name]) for c in cols.columns}


def recorded_frames(run: Path) -> dict[str, Frames]:
    """The MCAP's frames by bus and direction ("rig rx", "rig tx"), in file order."""
    out: dict[str, list[Frames]] = {}
    for r in McapRunReader(run / "run.mcap").frame_runs():
        out.setdefault(f"{r.bus} {r.direction}", []).append(r.frames)
    return {k: Frames.concatenate(v) for k, v in out.items()}


def export(run: Path, fmt: str, out: Path, capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["export", str(run), "--format", fmt, "--out", str(out)]) == 0
    return capsys.readouterr().out


def test_mdf4_export_reads_back_in_asammdf(demo_run, tmp_path, capsys):
    out = tmp_path / "run.mf4"
    text = export(demo_run, "mdf4", out, capsys)
    frames = recorded_frames(demo_run)
    total = sum(len(f) for f in frames.values())
    assert text.startswith(f"wrote {out}: {total} frames (CAN bus logging)")
    dbc = tmp_path / "rig.dbc"
    with h5py.File(demo_run / "run.h5") as f:
        dbc.write_text(f["meta/dbc/rig/text"][()].decode())
        displacement = f["displacement"][()]
    got = read_back("mdf", str(out), str(dbc))

    assert sorted(got["frames"]) == ["CAN_DataFrame rig rx", "CAN_DataFrame rig tx"]
    for key, fr in frames.items():
        back = got["frames"][f"CAN_DataFrame {key}"]
        t_ns = got["start_ns"] + np.rint(np.array(back["t"]) * 1e9).astype(np.int64)
        np.testing.assert_array_equal(t_ns, fr.t_ns)
        np.testing.assert_array_equal(back["id"], fr.id)
        np.testing.assert_array_equal(back["data"], fr.data)
        assert set(back["bus"]) == {1}
        assert set(back["dir"]) == {int(key.endswith("tx"))}
    assert got["attachments"] == ["rig.dbc"]

    expected = columns(demo_run)
    assert set(got["processed"]) == set(expected) - {"time"}
    for name, value in got["processed"].items():
        unit, values = expected[name]
        assert value["unit"] == unit, name
        np.testing.assert_array_equal(np.array(value["values"], float), values, err_msg=name)

    # the DBC decodes the bus logging: the actuator's displacement, frame by frame
    assert got["displacement"]["unit"] == "m"
    np.testing.assert_allclose(got["displacement"]["values"], displacement, rtol=0, atol=1e-12)


def test_parquet_export_keeps_values_and_units(demo_run, tmp_path, capsys):
    out = tmp_path / "run.parquet"
    text = export(demo_run, "parquet", out, capsys)
    expected = columns(demo_run)
    assert f"{len(expected)} channels" in text
    got = read_back("parquet", str(out))
    assert list(got["columns"]) == list(expected)
    assert list(got["columns"])[:3] == ["time", "sample", "complete"]
    for name, (unit, values) in expected.items():
        assert got["columns"][name]["unit"] == unit
        np.testing.assert_array_equal(np.array(got["columns"][name]["values"]), values)
    with h5py.File(demo_run / "run.h5") as f:
        assert got["start_ns"] == str(int(f["time"].attrs["start_arrival_ns"]))


def test_csv_export_reads_back_to_the_same_doubles(demo_run, tmp_path, capsys):
    out = tmp_path / "run.csv"
    export(demo_run, "csv", out, capsys)
    expected = columns(demo_run)
    got = read_back("csv", str(out))["columns"]
    assert list(got)[:2] == ["time [s]", "sample [1]"]
    for name, (unit, values) in expected.items():
        header = f"{name} [{unit}]" if unit else name
        np.testing.assert_array_equal(np.array(got[header]["values"]), values, err_msg=name)


def test_export_never_replaces_a_file(demo_run, tmp_path, capsys):
    out = tmp_path / "run.csv"
    out.write_text("keep me")
    assert main(["export", str(demo_run), "--format", "csv", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists: an export never replaces a file" in err
    assert out.read_text() == "keep me"
    assert not out.with_name("run.csv.partial").exists()


def test_export_of_a_directory_without_a_run_is_one_line(tmp_path, capsys):
    assert main(["export", str(tmp_path), "--format", "mdf4"]) == 2
    assert "is not a run directory" in capsys.readouterr().err


def test_a_missing_asammdf_breaks_only_the_mdf4_export(demo_run, tmp_path):
    def export_without_asammdf(fmt: str, out: Path) -> subprocess.CompletedProcess[str]:
        code = (
            "import sys\n"
            "sys.modules['asammdf'] = None\n"
            "from rigdaq.cli import main\n"
            f"sys.exit(main(['export', {str(demo_run)!r}, '--format', {fmt!r}, "
            f"'--out', {str(out)!r}]))\n"
        )
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)

    mdf = export_without_asammdf("mdf4", tmp_path / "run.mf4")
    assert mdf.returncode == 2 and mdf.stderr.count("\n") == 1
    assert "needs the Python package 'asammdf'" in mdf.stderr
    assert not (tmp_path / "run.mf4").exists()
    parquet = export_without_asammdf("parquet", tmp_path / "run.parquet")
    assert parquet.returncode == 0, parquet.stderr
    assert (tmp_path / "run.parquet").is_file()
