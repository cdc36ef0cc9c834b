"""MCAP recorder: exact round trip, independent readers (python mcap, @mcap/core), loss, chunks."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest
from mcap.reader import make_reader

from rigdaq.canmodel.frames import FLAG_BRS, FLAG_FD, Frames
from rigdaq.errors import RecordingError
from rigdaq.record.mcap_reader import McapRunReader, read_events, read_metadata
from rigdaq.record.mcap_writer import FrameRecorder

HERE = Path(__file__).resolve().parent
JS = HERE / "js"


def _frames(n: int, seed: int = 0, width: int = 8, t0: int = 1_765_674_123_000_000_000) -> Frames:
    rng = np.random.default_rng(seed)
    dlc = rng.integers(0, width + 1, n).astype(np.uint8)
    data = rng.integers(0, 256, (n, width)).astype(np.uint8)
    data[np.arange(width)[None, :] >= dlc[:, None]] = 0
    flags = rng.integers(0, 8, n).astype(np.uint8)
    if width == 64:
        flags |= FLAG_FD | FLAG_BRS
    t = t0 + np.cumsum(rng.integers(1, 200_000, n)).astype(np.int64)
    return Frames(t, rng.integers(0, 2**29, n).astype(np.uint32), flags, dlc, data)


def _same(a: Frames, b: Frames) -> None:
    for f in ("t_ns", "id", "flags", "dlc", "data"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Frames]]:
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    rx, tx, fd = _frames(20000, 1), _frames(3000, 2), _frames(500, 3, width=64)
    with FrameRecorder(
        path, buses=("rig", "aux"), metadata={"rig": {"name": "test"}}, chunk_size=64 << 10
    ) as rec:
        for i in range(0, len(rx), 997):
            assert rec.put_frames("rig", rx.take(slice(i, i + 997)))
        for i in range(0, len(tx), 100):
            assert rec.put_sent("rig", tx.take(slice(i, i + 100)))
        assert rec.put_frames("aux", fd)
        rec.put_samples(rx.t_ns, {"x": np.sin(np.arange(len(rx))), "y": np.full(len(rx), np.nan)})
        rec.put_event("step_start", "go", t_ns=int(rx.t_ns[0]), index=0, name="tare", type="tare")
    return path, {"/can/rig/rx": rx, "/can/rig/tx": tx, "/can/aux/rx": fd}


def test_round_trip_exact(recorded: tuple[Path, dict[str, Frames]]) -> None:
    path, sent = recorded
    reader = McapRunReader(path)
    got: dict[str, list[Frames]] = {}
    seqs: dict[str, list[np.ndarray]] = {}
    for run in reader.frame_runs():
        got.setdefault(run.topic, []).append(run.frames)
        seqs.setdefault(run.topic, []).append(run.sequence)
    assert reader.finished and not reader.truncated
    assert set(got) == set(sent)
    for topic, frames in sent.items():
        _same(Frames.concatenate(got[topic]), frames)
        np.testing.assert_array_equal(np.concatenate(seqs[topic]), np.arange(len(frames)))
    events = read_events(path)
    assert [e["kind"] for e in events] == ["step_start"]
    assert read_metadata(path)["rig"] == {"name": "test"}


def test_python_mcap_reader_in_a_separate_process(
    recorded: tuple[Path, dict[str, Frames]],
) -> None:
    path, sent = recorded
    out = subprocess.run(
        [sys.executable, str(HERE / "read_with_mcap.py"), str(path)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    res = json.loads(out.stdout)
    for topic, frames in sent.items():
        assert res["counts"][topic] == len(frames)
        rows = res["frames"][topic]
        assert [r[0] for r in rows] == frames.t_ns.tolist()
        assert all(r[1] <= r[0] for r in rows)  # a block's log time: its first frame's
        assert [r[2] for r in rows] == list(range(len(frames)))
        assert [r[3] for r in rows] == frames.id.tolist()
        assert [r[5] for r in rows] == [
            d[:n].tolist() for d, n in zip(frames.data, frames.dlc, strict=True)
        ]
    assert res["counts"]["/rigdaq/events"] == 1
    assert 0 < res["counts"]["/decoded/samples"] <= 50 * 3 + 2
    assert res["chunks"] > 1
    assert {"rig", "rigdaq.recorder", "rigdaq.event"} <= set(res["metadata"])


def _node_modules() -> Path:
    """@mcap/core installed with ``npm ci`` into a cache dir (RIGDAQ_NPM_CACHE or ~/.cache)."""
    cache = Path(os.environ.get("RIGDAQ_NPM_CACHE", Path.home() / ".cache" / "rigdaq-mcap-js"))
    cache.mkdir(parents=True, exist_ok=True)
    for name in ("package.json", "package-lock.json", "read_mcap.js"):
        shutil.copy(JS / name, cache / name)
    if not (cache / "node_modules" / "@mcap" / "core").is_dir():
        subprocess.run(
            ["npm", "ci", "--no-audit", "--no-fund", "--ignore-scripts"],
            cwd=cache,
            check=True,
            capture_output=True,
            timeout=300,
        )
    return cache


def test_typescript_mcap_reader(recorded: tuple[Path, dict[str, Frames]]) -> None:
    path, sent = recorded
    cache = _node_modules()
    out = subprocess.run(
        ["node", str(cache / "read_mcap.js"), str(path)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    res = json.loads(out.stdout)
    assert res["done"] is True
    total = sum(res["perTopic"].values())
    assert res["indexed"] == {"messages": total, "chunks": res["indexed"]["chunks"]}
    for topic, frames in sent.items():
        assert res["frames"][topic] == len(frames)  # frames in block messages (protobufjs)
        first = res["first"][topic]
        assert first["sequence"] == 0 and int(first["logTime"]) == frames.t_ns[0]
        block = first["block"]
        assert int(block["t0"]) == frames.t_ns[0] and block["id"] == frames.id[0]
        assert block["data"] == frames.data[0, : frames.dlc[0]].tolist()


def test_python_can_messages_are_recorded(tmp_path: Path) -> None:
    msgs = [
        can.Message(timestamp=1.5 + i, arbitration_id=0x50 + i, data=bytes([i, 2, 3]))
        for i in range(3)
    ]
    msgs.append(
        can.Message(
            timestamp=9.25,
            arbitration_id=0x1ABCDEF,
            is_extended_id=True,
            is_fd=True,
            bitrate_switch=True,
            data=bytes(range(12)),
        )
    )
    path = tmp_path / "m.mcap"
    with FrameRecorder(path) as rec:
        rec.put_sent("rig", msgs)
    runs = list(McapRunReader(path).frame_runs())
    back = Frames.concatenate(r.frames for r in runs).to_messages()
    for a, b in zip(msgs, back, strict=True):
        assert a.equals(b, timestamp_delta=1e-9)


def test_full_queue_is_counted_loss(tmp_path: Path) -> None:
    path = tmp_path / "q.mcap"
    rec = FrameRecorder(path, queue_frames=100)
    assert not rec.put_frames("rig", _frames(101))
    assert rec.put_frames("rig", _frames(50))
    stats = rec.close()
    assert stats.frames_lost == {"/can/rig/rx": 101}
    assert stats.frames_written == {"/can/rig/rx": 50}
    kinds = [e["kind"] for e in read_events(path)]
    assert "recorder_loss" in kinds
    assert json.loads(read_metadata(path)["rigdaq.recorder"]["stats"])["frames_lost"]


def test_chunks_close_on_time(tmp_path: Path) -> None:
    path = tmp_path / "t.mcap"
    rec = FrameRecorder(path, flush_interval=0.1)
    frames = _frames(30)
    for k in range(3):
        rec.put_frames("rig", frames.take(slice(10 * k, 10 * k + 10)))
        time.sleep(0.3)
    # not closed: what is on disk now is what a kill -9 would leave
    reader = McapRunReader(path)
    got = Frames.concatenate(r.frames for r in reader.frame_runs())
    assert reader.truncated and not reader.finished
    _same(got, frames)
    assert rec.stats().chunks == 3
    rec.close()


def _live(n: int, age: float) -> Frames:
    """``n`` frames received over the last ``age`` seconds (times on the wall clock)."""
    f = _frames(n)
    now = time.time_ns()
    return Frames(now - np.linspace(age * 1e9, 0, n).astype(np.int64), f.id, f.flags, f.dlc, f.data)


def _until_synced(rec: FrameRecorder, frames: int, timeout: float = 5.0) -> float:
    """[s] until ``frames`` rx frames are fsynced (timeout if never)."""
    t0 = time.monotonic()
    while rec.stats().frames_synced.get("/can/rig/rx", 0) < frames:
        assert time.monotonic() - t0 < timeout, "never synced"
        time.sleep(0.005)
    return time.monotonic() - t0


def test_steady_stream_is_durable_within_flush_interval(tmp_path: Path) -> None:
    """A frame stream handed over every 20 ms: every frame is written and fsynced within
    about ``flush_interval`` of being received, however the hand-overs fall against the writer's
    wake-ups (a frame queued while the writer slept used to wait a whole interval there before
    its chunk's own interval began: twice the bound)."""
    interval = 0.3
    rec = FrameRecorder(tmp_path / "s.mcap", flush_interval=interval)
    sent: list[tuple[int, int]] = []  # (frames so far, receive time of the last one)
    worst, synced = 0.0, 0
    t_end = time.monotonic() + 2.5
    while time.monotonic() < t_end:
        block = _live(20, 0.02)
        rec.put_frames("rig", block)
        sent.append(((sent[-1][0] if sent else 0) + len(block), int(block.t_ns[-1])))
        now, got = time.time_ns(), rec.stats().frames_synced.get("/can/rig/rx", 0)
        for total, t in sent:
            if synced < total <= got:
                worst = max(worst, (now - t) / 1e9)
        synced = got
        time.sleep(0.02)
    rec.close()
    assert synced > 0
    assert worst < interval + 0.2, worst


def test_frames_age_from_their_receive_time(tmp_path: Path) -> None:
    """Frames received 0.8 s before they are handed over are written within the rest of the
    1 s interval; frames whose times are not on this clock (an import) age from the hand-over."""
    rec = FrameRecorder(tmp_path / "a.mcap", flush_interval=1.0)
    rec.put_frames("rig", _live(100, 0.8))
    assert _until_synced(rec, 100) < 0.6
    rec.put_frames("rig", _frames(100))  # 2025: an imported log's times
    assert _until_synced(rec, 200) > 0.9
    rec.close()


def test_never_overwrites(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(b"precious")
    with pytest.raises(RecordingError, match="never overwritten"):
        FrameRecorder(path)
    assert path.read_bytes() == b"precious"


def test_decoded_channel_keeps_the_first_sample_of_each_period_across_blocks(
    tmp_path: Path,
) -> None:
    """Samples handed over in blocks of 7 at 1 kHz, the display at 50 Hz: one message per
    20 ms period (the first sample in it, wherever the block boundaries fall), values exact,
    null where a value is NaN."""
    path = tmp_path / "d.mcap"
    t = 1_765_674_123_000_000_000 + np.arange(1000, dtype=np.int64) * 1_000_000  # 1 kHz, 1 s
    x = np.arange(1000, dtype=np.float64) * 0.5
    y = np.where(np.arange(1000) % 40 == 0, np.nan, 1.0)
    with FrameRecorder(path, display_rate=50.0) as rec:
        for k in range(0, 1000, 7):
            rec.put_samples(t[k : k + 7], {"x": x[k : k + 7], "y": y[k : k + 7]})
    with open(path, "rb") as f:
        msgs = [
            json.loads(m.data)
            for _, c, m in make_reader(f).iter_messages()
            if c.topic == "/decoded/samples"
        ]
    assert [m["t_ns"] for m in msgs] == t[::20].tolist()
    assert [m["x"] for m in msgs] == x[::20].tolist()
    assert [m["y"] for m in msgs] == [None if k % 40 == 0 else 1.0 for k in range(0, 1000, 20)]
