"""HDF5 run files: the documented layout with units, gzip+shuffle, readable by h5dump."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from rigdaq.errors import RecordingError
from rigdaq.record.hdf5_read import RENAMED, read_dataset
from rigdaq.record.run import RunDir
from rigdaq.report.run_data import load_run

H5DUMP = "/usr/bin/h5dump"  # Debian package hdf5-tools


def test_layout_units_and_filters(live_run: RunDir) -> None:
    with h5py.File(live_run.hdf5) as f:
        n = f["time"].shape[0]
        for name in ("time", "displacement", "actuator_force", "loadcell_spring_force", "sample"):
            assert f[name].shape == (n,)
        assert f["time"].attrs["units"] == "s" and f["displacement"].attrs["units"] == "m"
        assert f["cells/L1/force"].attrs["units"] == "N"
        assert f["cells/L1/ratio"].attrs["units"] == "V/V"
        assert sorted(f["cells"]) == sorted(f.attrs["cells"].split(","))
        assert len(f["cells"]) == 12
        for lc in ("front", "rear"):
            d = f[f"loads/{lc}"]
            assert d.shape == (n, 6) and d.attrs["columns"] == "Fx,Fy,Fz,Mx,My,Mz"
            assert d.compression == "gzip" and d.shuffle and d.chunks is not None
        assert f["hangers"].attrs["columns"] == "FxF,FzF,FxR,FzR"
        np.testing.assert_array_equal(f["hangers"][:, 1], f["loads/front"][:, 2])
        np.testing.assert_array_equal(
            f["loadcell_spring_force"][()], -(f["loads/front"][:, 2] + f["loads/rear"][:, 2])
        )
        dt = np.diff(f["time"][()])
        np.testing.assert_allclose(dt, 1 / f.attrs["sample_rate"])
        rig = f["meta/rig"].attrs
        assert rig["sha256"].startswith("sha256:") and "rigdaq: rig/1" in rig["yaml"]
        assert f["meta/calibration/L1"].attrs["sha256"].startswith("sha256:")
        assert f["link_health"].attrs["samples_complete"] == n


def test_h5dump_reads_it_without_rigdaq(live_run: RunDir) -> None:
    out = subprocess.run(
        [H5DUMP, "-d", "/cells/L4/force", "-s", "0", "-c", "5", str(live_run.hdf5)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    assert "FILTERS" not in out or "DEFLATE" in out
    with h5py.File(live_run.hdf5) as f:
        first = f["cells/L4/force"][0]
    body = out.split("DATA {")[1]
    assert f"{first:.6g}"[:6] in body.replace(" ", "")
    header = subprocess.run(
        [H5DUMP, "-p", "-H", str(live_run.hdf5)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    assert "DEFLATE" in header and "SHUFFLE" in header
    assert 'DATASET "steps"' in header and 'GROUP "meta"' in header
    steps = subprocess.run(
        [H5DUMP, "-d", "/steps", str(live_run.hdf5)], capture_output=True, text=True, check=True
    ).stdout
    assert '"signal 3"' in steps


def test_a_file_written_before_the_rename_still_reads(live_run: RunDir, tmp_path: Path) -> None:
    """Files written before ``/loadcell_spring_force`` was named so hold it as
    ``/spring_force``: the readers take either, with the same values."""
    old = tmp_path / "run" / "run.h5"
    old.parent.mkdir()
    shutil.copy(live_run.hdf5, old)
    with h5py.File(old, "a") as f:
        f.move("loadcell_spring_force", "spring_force")
    with h5py.File(live_run.hdf5) as new, h5py.File(old) as f:
        assert "loadcell_spring_force" not in f
        np.testing.assert_array_equal(
            read_dataset(f, "loadcell_spring_force"), new["loadcell_spring_force"][()]
        )
    assert RENAMED == {"loadcell_spring_force": "spring_force"}
    back = load_run(old)
    np.testing.assert_array_equal(
        back.loadcell_spring_force, load_run(live_run.hdf5).loadcell_spring_force
    )
    with h5py.File(old) as f, pytest.raises(RecordingError, match="actuator_spring"):
        read_dataset(f, "actuator_spring")
