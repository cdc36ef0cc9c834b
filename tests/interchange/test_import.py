"""``rigdaq import``: the demo run's frames written by python-can's BLF, ASC and candump-log
writers (and by ``rigdaq export`` as MF4) become runs whose HDF5 equals the original's."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import can
import h5py
import numpy as np
import pytest

from rigdaq.cli import main
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.process import process_run

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
#: Datasets that come from a run's events (steps, zero checks), which a bus log does not hold.
FROM_EVENTS = ("steps", "zero_drift")


def datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path) as f:
        f.visititems(
            lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None
        )
    return out


@pytest.fixture(scope="module")
def messages(demo_run: Path) -> list[can.Message]:
    """The demo run's frames as python-can messages (sent ones with is_rx False), file order."""
    out = []
    for run in McapRunReader(demo_run / "run.mcap").frame_runs():
        for m in run.frames.to_messages(channel="can0"):
            m.is_rx = run.direction == "rx"
            out.append(m)
    return out


@pytest.fixture(scope="module")
def reprocessed(demo_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo run's HDF5 as ``rigdaq process`` derives it from the MCAP."""
    copy = tmp_path_factory.mktemp("reprocessed") / demo_run.name
    copy.mkdir()
    shutil.copy(demo_run / "run.mcap", copy / "run.mcap")
    return process_run(copy).path


def tare_window(h5: Path) -> str:
    with h5py.File(h5) as f:
        (tare,) = f["tare"][()]
    assert tare["applies_from"] == tare["sample_stop"]
    return f"{tare['sample_start']}:{tare['sample_stop']}"


def import_run(log: Path, out: Path, tare: str, capsys: pytest.CaptureFixture[str]) -> Path:
    argv = ["import", str(log), "--rig", str(RIG), "--out", str(out), "--tare", tare]
    assert main(argv) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    (h5,) = out.glob("*/run.h5")
    assert f"wrote {h5}:" in text and "0 frames lost" in text
    return h5


def assert_same_run(imported: Path, original: Path, exact: bool) -> None:
    a, b = datasets(imported), datasets(original)
    series = sorted(k for k in b if not k.startswith(("meta/", *FROM_EVENTS)))
    assert series == sorted(k for k in a if not k.startswith(("meta/", *FROM_EVENTS)))
    for name in series:
        if name in ("link_health/json", "damage/json"):
            assert json.loads(a[name]) == json.loads(b[name]) or not exact
        elif exact or a[name].dtype.kind != "f":
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
        else:  # live conversion runs in other block sizes: sums may differ in the last bit
            np.testing.assert_allclose(a[name], b[name], rtol=1e-14, atol=1e-9, err_msg=name)
    assert len(a["loads/front"]) > 10_000


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_a_python_can_log_imports_to_the_same_hdf5(
    suffix, messages, demo_run, reprocessed, tmp_path, capsys
):
    log = tmp_path / f"demo{suffix}"
    with can.Logger(log) as writer:
        for m in messages:
            writer.on_message_received(m)
    h5 = import_run(log, tmp_path / "runs", tare_window(demo_run / "run.h5"), capsys)
    assert_same_run(h5, reprocessed, exact=True)
    assert_same_run(h5, demo_run / "run.h5", exact=False)
    with h5py.File(h5) as f:
        record = f["meta/import"]
        assert record.attrs["format"] == {".blf": "blf", ".asc": "asc", ".log": "candump"}[suffix]
        assert record.attrs["sha256"].startswith("sha256:")


def test_an_mdf4_export_imports_back(demo_run, reprocessed, tmp_path, capsys):
    mf4 = tmp_path / "demo.mf4"
    assert main(["export", str(demo_run), "--format", "mdf4", "--out", str(mf4)]) == 0
    h5 = import_run(mf4, tmp_path / "runs", tare_window(demo_run / "run.h5"), capsys)
    assert_same_run(h5, reprocessed, exact=True)


def test_two_log_channels_on_a_one_bus_rig_need_bus_options(messages, tmp_path, capsys):
    log = tmp_path / "two.log"
    with can.Logger(log) as writer:
        for i, m in enumerate(messages[:2000]):
            writer.on_message_received(
                can.Message(
                    timestamp=m.timestamp,
                    arbitration_id=m.arbitration_id,
                    data=m.data,
                    channel="can0" if i % 2 else "can1",
                )
            )
    out = tmp_path / "runs"
    argv = ["import", str(log), "--rig", str(RIG), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--bus" in err and "'can0', 'can1'" in err
    assert not any(out.iterdir())  # the failed import leaves no run behind
    assert main([*argv, "--bus", "rig=can0", "--bus", "rig=can1"]) == 0


def test_a_log_of_unknown_format_is_refused_in_one_line(tmp_path, capsys):
    log = tmp_path / "demo.txt"
    log.write_text("nothing")
    assert main(["import", str(log), "--rig", str(RIG), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "demo.txt" in err and ".blf" in err


def test_the_demo_blf_cut_to_a_third_says_data_lost(messages, tmp_path, capsys):
    log = tmp_path / "demo.blf"
    with can.Logger(log) as writer:
        for m in messages:
            writer.on_message_received(m)
    data = log.read_bytes()
    log.write_bytes(data[: len(data) // 3])
    out = tmp_path / "runs"
    assert main(["import", str(log), "--rig", str(RIG), "--out", str(out)]) == 3
    text = capsys.readouterr().out
    assert "DATA LOST" in text and "ends early" in text and f"of the {len(messages)}" in text
    kept = sum(len(r.frames) for r in McapRunReader(next(out.glob("*/run.mcap"))).frame_runs())
    assert 0 < kept < len(messages) and f"{kept} frames read" in text


def test_a_candump_log_cut_mid_line_keeps_its_complete_lines(messages, tmp_path, capsys):
    log = tmp_path / "demo.log"
    with can.Logger(log) as writer:
        for m in messages[:1000]:
            writer.on_message_received(m)
    lines = log.read_bytes().splitlines(keepends=True)
    log.write_bytes(b"".join(lines[:600]) + lines[600][:30])  # 600 lines and a cut one
    out = tmp_path / "runs"
    assert main(["import", str(log), "--rig", str(RIG), "--out", str(out)]) == 3
    text = capsys.readouterr().out
    assert "DATA LOST" in text and "the last line is cut" in text and "600 frames read" in text
    kept = sum(len(r.frames) for r in McapRunReader(next(out.glob("*/run.mcap"))).frame_runs())
    assert kept == 600


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".trc", ".csv", ".mf4"])
def test_random_bytes_are_refused_in_one_line_naming_the_format(suffix, tmp_path, capsys):
    log = tmp_path / f"noise{suffix}"
    log.write_bytes(np.random.default_rng(5).integers(0, 256, 20_000, np.uint8).tobytes())
    out = tmp_path / "runs"
    assert main(["import", str(log), "--rig", str(RIG), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rigdaq import: error:") and log.name in err
    assert "expected a" in err and not out.exists()


def test_an_mdf4_without_bus_logging_is_refused(tmp_path, capsys):
    from asammdf import MDF, Signal

    mf4 = tmp_path / "plain.mf4"
    with MDF(version="4.10") as mdf:
        mdf.append([Signal(np.arange(5.0), np.arange(5) / 10, name="force")])
        mdf.save(mf4)
    assert main(["import", str(mf4), "--rig", str(RIG), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no CAN bus logging channel group" in err
