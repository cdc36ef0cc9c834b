"""Crash safety: kill -9 mid-run then recover; a full disk stops the run cleanly."""

from __future__ import annotations

import errno
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from rigdaq.canmodel.codec import BlockDecoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config import Rig
from rigdaq.errors import RecordingError
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.recover import recover_mcap, recover_run
from rigdaq.record.run import open_run, run_info

from ..processes import running
from .realtime_kill import RunEnded, kill_once

HERE = Path(__file__).resolve().parent
RATE = 16000.0  # frames/s received: four times the rig's 4,000 at 500 Hz


def _run_child(root: Path, seconds: float) -> tuple[Path, list[tuple[int, int, int]]]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    argv = [sys.executable, str(HERE / "kill_child.py"), str(root), str(RATE)]
    with running(argv, stdout=subprocess.PIPE, text=True, env=env) as child:
        assert child.stdout is not None
        first = child.stdout.readline().split()
        assert first[0] == "run", first
        run_dir = Path(first[1])
        progress: list[tuple[int, int, int]] = []
        # the clock starts at the first durable chunk: a fresh checkout first compiles the numba
        # frame encoder, which can take longer than the whole test window
        give_up = time.monotonic() + 120.0
        deadline = give_up
        while time.monotonic() < min(deadline, give_up):
            line = child.stdout.readline().split()
            if line and line[0] == "put":
                progress.append((int(line[1]), int(line[2]), int(line[3])))
                if deadline == give_up and progress[-1][2] > 0:
                    deadline = time.monotonic() + seconds
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
        progress += [
            (int(p[1]), int(p[2]), int(p[3]))
            for p in (ln.split() for ln in child.stdout)
            if p[:1] == ["put"]
        ]
    return run_dir, progress


def test_kill9_then_recover(rig: Rig, tmp_path: Path) -> None:
    run_dir, progress = _run_child(tmp_path, 1.8)
    rd = open_run(run_dir)
    assert rd.mcap_partial.exists() and not rd.mcap.exists()
    before = run_info(run_dir)
    assert before.state == "unfinished" and before.steps[0]["name"] == "signal"
    report, h5 = recover_run(run_dir)
    # every frame the recorder had made durable before the kill is there (on a machine that
    # gives the writer thread its share, that is everything handed over 1 s before the kill)
    safe = max(s for t, _, s in progress)
    assert safe > 0, "the writer never flushed a chunk"
    got = report.frames["/can/rig/rx"]
    assert got >= safe, report.summary()
    assert got <= progress[-1][1]
    assert report.contiguous
    assert report.first_ns is not None and report.last_ns is not None
    assert report.unflushed_s < 1.0
    # the frames themselves: the amplifier counters run without a gap
    reader = McapRunReader(rd.mcap)
    rx = Frames.concatenate(r.frames for r in reader.frame_runs() if r.direction == "rx")
    assert reader.finished and len(rx) == got
    # the last frame kept is the last of its block, not the block's first (its log time)
    assert report.last_frame_ns["/can/rig/rx"] == int(rx.t_ns.max()) > report.last_ns - 10**9
    dec = BlockDecoder(rig.can.buses[0].dbc)
    fb = rx.take(rx.id == 0x080)
    counter = dec.decode_message("ACTUATOR_FB", fb.data)["counter"]
    assert np.all(np.diff(counter) % 4096 == 1)
    assert h5 is not None
    with h5py.File(h5, "r") as f:
        assert f["time"].shape[0] == len(fb)
        assert np.all(np.diff(f["sample"][()]) == 1)
    assert (rd.path / "run.h5.crashed").exists()
    info = run_info(run_dir)
    assert info.state == "recovered" and info.steps[0]["status"] == "open"
    with pytest.raises(RecordingError, match="nothing to recover"):
        recover_run(run_dir)


def test_realtime_kill9_loses_under_a_second(tmp_path: Path) -> None:
    """kill -9 of ``rigdaq run --virtual --realtime`` at random times after recording began,
    then ``rigdaq recover``: each kill loses under 1 s of received frames (kill time - last
    frame recovered; docs/recording.md). bench/kill_loss.py measures ten.

    A run that stops on its own first (on a machine too busy for the real-time rig its
    actuator trips) was not killed and is tried again, up to 8 runs for the 3 kills."""
    rng = random.Random(19)
    kills, ended = [], []
    for attempt in range(8):
        try:
            kills.append(kill_once(tmp_path / str(attempt), rng.uniform(0.3, 3.0)))
        except RunEnded as exc:
            ended.append(str(exc).strip().splitlines()[-4:])
        if len(kills) == 3:
            break
    for kill in kills:
        assert kill.recover == 0 and kill.report["contiguous"], kill.report
        assert kill.frames > 0
        assert 0.0 < kill.lost_s < 1.0, (kill.delay_s, kill.lost_s, kill.report)
    if len(kills) < 2:
        pytest.skip(f"{len(ended)} real-time runs stopped on their own before the kill: {ended}")


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    try:
        res = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
            capture_output=True,
        )
    except FileNotFoundError:
        return False
    return res.returncode == 0


@pytest.fixture()
def small_disk(tmp_path: Path):  # type: ignore[no-untyped-def]
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "2m"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield disk
    subprocess.run(["umount", str(disk)], check=False)


def test_full_disk_stops_cleanly(rig: Rig, small_disk: Path, tmp_path: Path) -> None:
    from rigdaq.bus.samples import SampleDecoder
    from rigdaq.record.live import LiveRecording
    from rigdaq.record.synthetic import SyntheticFrames

    dec = SampleDecoder(rig.can)
    live = LiveRecording(rig, dec.columns, small_disk, recorder_options={"flush_interval": 0.05})
    gen = SyntheticFrames(rig.can)
    error = None
    for _ in range(2000):
        rx, tx = gen.block(100)
        try:
            live.add({"rig": rx}, dec.process({"rig": rx}))
            live.sent("rig", tx)
        except RecordingError as exc:
            error = exc
            break
        time.sleep(0.002)
    assert error is not None and "disk full" in str(error)
    with pytest.raises(RecordingError):
        live.finish()
    # nothing written before the error is damaged: recovery reads it all, without gaps
    target = tmp_path / "recovered.mcap"
    report = recover_mcap(live.run.mcap_partial, target)
    assert report.contiguous and report.frames["/can/rig/rx"] > 10000
    assert report.corrupt is None


def test_enospc_at_the_os_boundary(tmp_path: Path) -> None:
    """Where no tmpfs can be mounted: the same path through a stream whose write fails."""
    from rigdaq.record.mcap_writer import FrameRecorder

    path = tmp_path / "x.mcap"
    rec = FrameRecorder(path, flush_interval=0.05)
    real = rec._stream

    class Full:
        def write(self, data: bytes) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name: str) -> object:
            return getattr(real, name)

    rec.put_frames("rig", _frames_for_test())
    time.sleep(0.3)
    rec._file.stream = Full()  # type: ignore[assignment]
    rec.put_frames("rig", _frames_for_test())
    time.sleep(0.3)
    with pytest.raises(RecordingError, match="disk full"):
        rec.check()
    with pytest.raises(RecordingError):
        rec.close()
    report = recover_mcap(path, tmp_path / "r.mcap")
    assert report.frames == {"/can/rig/rx": 100} and report.contiguous


def _frames_for_test() -> Frames:
    n = 100
    return Frames(
        1_765_674_123_000_000_000 + np.arange(n, dtype=np.int64) * 1000,
        np.full(n, 0x101, np.uint32),
        np.zeros(n, np.uint8),
        np.full(n, 8, np.uint8),
        np.zeros((n, 8), np.uint8),
    )
