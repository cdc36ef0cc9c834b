"""An imported log is a finished run in the log's own time: ``info`` and ``ls`` give the log's
duration (last frame - first frame, whatever date its reader gives the file) and its stop
record; ``--tare`` outside the run's samples is refused naming the samples there are; the MDF4
export of a run never has a negative time; an error frame's DLC field names no length."""

from __future__ import annotations

import re
from pathlib import Path

import can
import h5py
import pytest

from rigdaq.canmodel.frames import FLAG_ERROR, Frames
from rigdaq.cli import main
from rigdaq.config import load_rig
from rigdaq.record.mcap_reader import McapRunReader, read_events
from rigdaq.record.mcap_writer import FrameRecorder
from rigdaq.record.metadata import run_metadata
from rigdaq.record.process import process_run
from rigdaq.record.run import finish_file, new_run, run_info

from ..field_data import FIELD_LOGS

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
FIELD = FIELD_LOGS
#: Field logs python-can or asammdf read whole (the other tools' layouts are refused).
FIELD_LOGS = sorted(
    [*FIELD.glob("pycan_*.asc"), *FIELD.glob("pycan_*.blf"), *FIELD.glob("css_*.MF4")]
)
T0 = 1_700_000_000.0


def one_run(out: Path) -> Path:
    (run,) = [p for p in out.iterdir() if p.is_dir()]
    return run


def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 0, capsys.readouterr().err
    return capsys.readouterr().out


def refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def assert_finished_run(run: Path, first_ns: int, last_ns: int, capsys) -> None:
    """``info`` and ``ls`` of ``run`` give the span [first, last] and a stop record."""
    info = run_info(run)
    assert info.start_ns == first_ns
    assert info.duration_s == pytest.approx((last_ns - first_ns) / 1e9, abs=1e-9)
    assert info.exit_status == "success" and info.state == "finished"
    times = [e["t_ns"] for e in read_events(run / "run.mcap")]
    assert min(times) >= first_ns and max(times) == last_ns  # log time, not the import's
    text = cli(["info", str(run)], capsys)
    assert f"duration {(last_ns - first_ns) / 1e9:.1f} s" in text
    assert "exit status: success" in text and "no stop record" not in text
    (line,) = cli(["ls", str(run.parent)], capsys).splitlines()
    assert " finished " in line and f" {(last_ns - first_ns) / 1e9:.1f} s " in line


def frame_span(run: Path) -> tuple[int, int]:
    """The first and last frame time [ns] of a run's MCAP, read back."""
    runs = [r.frames.t_ns for r in McapRunReader(run / "run.mcap").frame_runs()]
    return min(int(t.min()) for t in runs), max(int(t.max()) for t in runs)


def log_span(log: Path) -> float:
    """Last frame - first frame [s] of a log, as python-can (or asammdf for MF4) reads it."""
    if log.suffix.lower() == ".mf4":
        from asammdf import MDF

        with MDF(log) as mdf:
            t = [
                mdf.get(f"{kind}.BusChannel", i).timestamps
                for i, g in enumerate(mdf.groups)
                for kind in ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame")
                if g.channel_group.cycles_nr
                and f"{kind}.BusChannel" in {c.name for c in g.channels}
            ]
        return float(max(x.max() for x in t) - min(x.min() for x in t))
    times = [m.timestamp for m in can.LogReader(log)]
    return max(times) - min(times)


@pytest.mark.parametrize("suffix", [".asc", ".blf", ".log", ".mf4"])
def test_an_import_is_a_finished_run_of_the_logs_duration(suffix, tmp_path, capsys):
    log = tmp_path / f"log{suffix}"
    with can.Logger(log) as writer:
        for k in range(400):  # 12.4 s from the first frame to the last
            m = can.Message(timestamp=T0 + 0.031 * k, arbitration_id=0x123, data=bytes(8))
            writer.on_message_received(m)
    out = tmp_path / "runs"
    cli(["import", str(log), "--rig", str(RIG), "--out", str(out)], capsys)
    run = one_run(out)
    first, last = frame_span(run)
    assert (last - first) / 1e9 == pytest.approx(log_span(log), abs=2e-6) == 12.369
    assert_finished_run(run, first, last, capsys)


def test_a_run_starts_at_its_earliest_frame_in_whatever_block_it_comes(tmp_path, capsys):
    """MF4 groups are read one at a time: the error frame group holds the log's first frame."""
    log = tmp_path / "error-first.mf4"
    with can.Logger(log) as writer:
        writer.on_message_received(
            can.Message(timestamp=T0, is_error_frame=True, data=bytes(8), channel=0)
        )
        for k in range(5):
            m = can.Message(timestamp=T0 + 1 + k, arbitration_id=0x10, data=bytes(8), channel=0)
            writer.on_message_received(m)
    out = tmp_path / "runs"
    cli(["import", str(log), "--rig", str(RIG), "--out", str(out)], capsys)
    run = one_run(out)
    first, last = frame_span(run)
    assert abs(first - int(T0 * 1e9)) < 1000 and (last - first) / 1e9 == pytest.approx(5.0)
    assert_finished_run(run, first, last, capsys)  # 5.0 s: from the error frame on


@pytest.mark.skipif(not FIELD_LOGS, reason="field logs absent")
@pytest.mark.parametrize("log", FIELD_LOGS, ids=[p.name for p in FIELD_LOGS])
def test_a_field_log_imports_as_a_run_of_its_own_duration(log, tmp_path, capsys):
    """python-can dates some BLFs to 2047 and reads ASC times as the header says: only the
    frames' times make the duration."""
    out = tmp_path / "runs"
    argv = ["import", str(log), "--rig", str(RIG), "--out", str(out)]
    err = refused([*argv, "--bus", "rig=nothing"], capsys)  # a channel the log lacks
    channels = re.findall(r"(\w+) \((\d+) frames\)", err)  # every channel, from the refusal
    assert channels
    for channel, _ in channels:
        argv += ["--bus", f"rig={channel}"]
    cli(argv, capsys)
    run = one_run(out)
    first, last = frame_span(run)
    assert (last - first) / 1e9 == pytest.approx(log_span(log), abs=2e-6)
    assert sum(int(n) for _, n in channels) == sum(
        len(r.frames) for r in McapRunReader(run / "run.mcap").frame_runs()
    )
    assert_finished_run(run, first, last, capsys)


@pytest.fixture(scope="module")
def late_log(demo_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo run's second half as a candump log: its samples do not start at 0."""
    messages = []
    for r in McapRunReader(demo_run / "run.mcap").frame_runs():
        for m in r.frames.to_messages(channel="can0"):
            m.is_rx = r.direction == "rx"
            messages.append(m)
    messages.sort(key=lambda m: m.timestamp)
    log = tmp_path_factory.mktemp("late") / "late.log"
    with can.Logger(log) as writer:
        for m in messages[len(messages) // 2 :]:
            writer.on_message_received(m)
    return log


def tare_refusal(log: Path, tare: str, out: Path, capsys) -> str:
    err = refused(
        ["import", str(log), "--rig", str(RIG), "--out", str(out), "--tare", tare], capsys
    )
    assert "--tare" in err and f"'{tare}'" in err
    assert not out.exists() or not any(out.iterdir())  # the refused import leaves no run
    return err


def test_a_tare_outside_the_samples_is_refused_naming_them(late_log, tmp_path, capsys):
    out = tmp_path / "runs"
    err = tare_refusal(late_log, "0:100", out, capsys)  # before the first sample
    ((lo, hi),) = re.findall(r"samples (\d+):(\d+)", err)
    assert int(lo) > 100
    after = tare_refusal(late_log, f"{hi}:{int(hi) + 50}", out, capsys)  # after the last
    assert f"samples {lo}:{hi}" in after
    part = f"{int(lo) - 10}:{int(lo) + 90}"  # partly before the first sample
    assert f"samples {lo}:{hi}" in tare_refusal(late_log, part, out, capsys)
    window = f"{lo}:{int(lo) + 100}"  # the range named is the run's own
    cli(["import", str(late_log), "--rig", str(RIG), "--out", str(out), "--tare", window], capsys)
    with h5py.File(one_run(out) / "run.h5") as f:
        assert (int(f["sample"][0]), int(f["sample"][-1]) + 1) == (int(lo), int(hi))
        assert len(f["tare"]) == 1 and f["tare"]["sample_start"][0] == int(lo)


def test_a_tare_on_an_import_without_samples_is_refused(tmp_path, capsys):
    log = tmp_path / "other.blf"  # frames of no message of the rig's DBC
    with can.Logger(log) as writer:
        for k in range(50):
            m = can.Message(timestamp=T0 + k, arbitration_id=0x7E0, data=bytes(8))
            writer.on_message_received(m)
    err = tare_refusal(log, "0:10", tmp_path / "runs", capsys)
    assert "holds none" in err


@pytest.fixture(scope="module")
def early_frames_run(demo_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo's frames in a run whose start is 17 ms after its first frame (a recorder
    receives frames before the run's start, by how much varies from run to run)."""
    first, _ = frame_span(demo_run)
    rd = new_run(tmp_path_factory.mktemp("early"))
    meta = run_metadata(load_rig(RIG), run_id=rd.id, start_ns=first + 17_000_000)
    with FrameRecorder(rd.mcap_partial, buses=["rig"], metadata=meta) as rec:
        for r in McapRunReader(demo_run / "run.mcap").frame_runs():
            rec.wait_room(len(r.frames))
            rec.put_frames(r.bus, r.frames, r.direction)
    finish_file(rd.mcap_partial)
    process_run(rd.path)
    return rd.path


def test_the_mdf4_export_starts_at_the_first_frame(early_frames_run, tmp_path, capsys):
    """Frames received before the run's start: no time of the MDF4 file is negative."""
    from asammdf import MDF

    first, _ = frame_span(early_frames_run)
    out = tmp_path / "run.mf4"
    cli(["export", str(early_frames_run), "--format", "mdf4", "--out", str(out)], capsys)
    with MDF(out) as mdf:
        start = mdf.header.start_time.timestamp()
        assert start * 1e9 == pytest.approx(first - first % 1000, abs=1000)
        lows = [float(mdf.get_master(i).min()) for i in range(len(mdf.groups))]
        assert min(lows) >= 0.0 and min(lows) < 1e-6
        assert "from the first frame" in mdf.header.comment


def test_an_error_frames_dlc_field_is_cut_to_its_bytes(tmp_path):
    """Vector BLFs store an error frame's DLC field as 102: no length, so the frame is kept
    with the 8 bytes it holds (a data frame keeps its DLC; a remote frame requests one)."""
    msgs = [
        can.Message(
            timestamp=T0,
            arbitration_id=0x1999,
            is_error_frame=True,
            dlc=102,
            data=bytes(range(8)),
            check=False,
        ),
        can.Message(timestamp=T0 + 1, arbitration_id=0x12, is_remote_frame=True, dlc=4),
        can.Message(timestamp=T0 + 2, arbitration_id=0x13, data=bytes(3)),
    ]
    frames = Frames.from_messages(msgs, width=None)
    assert frames.dlc.tolist() == [8, 4, 3] and frames.width == 8
    assert frames.flags[0] & FLAG_ERROR
    with FrameRecorder(tmp_path / "run.mcap", buses=["rig"]) as rec:
        rec.put_frames("rig", frames)
    (back,) = list(McapRunReader(tmp_path / "run.mcap").frame_runs())
    assert back.frames.dlc.tolist() == [8, 4, 3]
    assert bytes(back.frames.data[0]) == bytes(range(8))


@pytest.mark.skipif(not (FIELD / "pycan_test_CanErrorFrameExt.blf").exists(), reason="absent")
def test_the_field_blf_of_dlc_102_error_frames_imports(tmp_path, capsys):
    log = FIELD / "pycan_test_CanErrorFrameExt.blf"
    assert {m.dlc for m in can.LogReader(log)} == {102}
    out = tmp_path / "runs"
    cli(["import", str(log), "--rig", str(RIG), "--out", str(out), "--bus", "rig=4368"], capsys)
    (r,) = list(McapRunReader(one_run(out) / "run.mcap").frame_runs())
    assert len(r.frames) == 2 and (r.frames.flags & FLAG_ERROR).all()
    assert r.frames.dlc.tolist() == [8, 8]


def test_a_data_frame_longer_than_can_allows_is_damage_named_with_its_log(tmp_path, capsys):
    """The reader, not the recorder, meets it: the frames before are kept, DATA LOST, exit 3."""
    log = tmp_path / "long-dlc.blf"  # a data frame with a DLC of 100: no CAN frame is so long
    with can.Logger(log) as writer:
        writer.on_message_received(can.Message(timestamp=T0, arbitration_id=0x11, data=bytes(8)))
        writer.on_message_received(
            can.Message(timestamp=T0 + 1, arbitration_id=0x124, dlc=100, data=bytes(8), check=False)
        )
    out = tmp_path / "runs"
    assert main(["import", str(log), "--rig", str(RIG), "--out", str(out)]) == 3
    printed = capsys.readouterr().out
    assert "DATA LOST reading" in printed and "long-dlc.blf" in printed and "DLC 100" in printed
    assert "1 frames read" in printed
    assert len(list(out.iterdir())) == 1  # the run of the frame before is kept
