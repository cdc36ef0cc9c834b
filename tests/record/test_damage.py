"""Damaged recordings: a damaged chunk costs that chunk only, and every command says so.

A real recording (the live recorder, 6 chunks) is damaged as a disk or a copy would damage it
(a flipped bit, a corrupted length field or compression name, a zeroed region, a broken
metadata record); what rigdaq's reader keeps is compared with what the ``mcap`` package reads
from the undamaged chunks.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from mcap.reader import make_reader

from rigdaq.cli import main
from rigdaq.config import Rig
from rigdaq.record.losses import DATA_LOST
from rigdaq.record.run import RunDir

from .conftest import record_live
from .damage_tools import OP_CHUNK, chunk_keys, kept_at_least, read_keys, snapshot, top_records


@pytest.fixture(scope="module")
def live_run(rig: Rig, tmp_path_factory: pytest.TempPathFactory) -> RunDir:
    """A live run in small chunks (frame blocks compress well: 1 MiB chunks would be few),
    closed by size, not by the clock, so where they fall does not depend on the machine's pace."""
    root = tmp_path_factory.mktemp("recordings")
    return record_live(rig, root, chunk_size=16 << 10, flush_interval=3600.0)


def _copy(run: RunDir, tmp_path: Path, *, crashed: bool = False) -> Path:
    """A copy of the run; ``crashed``: as kill -9 leaves it (partial MCAP, no HDF5)."""
    dst = tmp_path / run.id
    shutil.copytree(run.path, dst)
    if crashed:
        (dst / "run.mcap").rename(dst / "run.mcap.partial")
        (dst / "run.h5").unlink()
    return dst


def _damage(path: Path, offset: int, data: bytes) -> None:
    with open(path, "r+b") as f:
        f.seek(offset)
        f.write(data)


def _chunk(path: Path, k: int) -> tuple[int, int]:
    chunks = [(a, b) for op, a, b in top_records(path.read_bytes()) if op == OP_CHUNK]
    return chunks[k]


@pytest.mark.parametrize(
    "kind", ["bit flip", "length field", "compression name", "zeroed", "opcode"]
)
def test_one_damaged_chunk_costs_that_chunk_only(
    live_run: RunDir, tmp_path: Path, kind: str
) -> None:
    run = _copy(live_run, tmp_path)
    mcap = run / "run.mcap"
    clean = mcap.read_bytes()
    a, b = _chunk(mcap, 2)
    if kind == "bit flip":
        _damage(mcap, (a + b) // 2, bytes([clean[(a + b) // 2] ^ 0x10]))
    elif kind == "length field":
        _damage(mcap, a + 1, struct.pack("<Q", 1 << 40))
    elif kind == "compression name":
        _damage(mcap, a + 9 + 32, b"zstX")
    elif kind == "zeroed":
        _damage(mcap, a + 100, bytes(4096))
    else:
        _damage(mcap, a, b"\x66")
    keys, reader = read_keys(mcap)
    lost = chunk_keys(clean)[2][2]
    if kind == "length field":  # the chunk's own fields give its length: read whole (CRC)
        assert keys == kept_at_least(clean, 0, 0) and not reader.damage and reader.finished
        return
    assert keys == kept_at_least(clean, a, b) and not keys & lost and lost
    assert reader.finished and len(reader.damage) == 1 and reader.damage[0].offset == a
    if kind in ("bit flip", "zeroed"):  # the header survived: the time span lost is known
        assert reader.damage[0].start_ns is not None


def test_process_info_and_recover_say_what_was_lost(
    live_run: RunDir, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["info", str(live_run.path)]) == 0
    assert "every chunk intact" in capsys.readouterr().out
    run = _copy(live_run, tmp_path, crashed=True)
    mcap = run / "run.mcap.partial"
    clean = mcap.read_bytes()
    # a chunk of received frames past the tare window (samples 100-600, 7 frames a sample:
    # losing those would refuse the tare) with frames after it, which bound the time lost
    rx = [
        (i, min(q for topic, q in keys if topic == "/can/rig/rx"))
        for i, (_, _, keys) in enumerate(chunk_keys(clean))
        if "/can/rig/rx" in dict(keys)
    ]
    k = next(i for i, first in rx[:-1] if first > 600 * 7)
    a, b = _chunk(mcap, k)
    _damage(mcap, a + 500, b"\xff" * 8)
    lost = len(chunk_keys(clean)[k][2])
    assert main(["info", str(run)]) == DATA_LOST
    out = capsys.readouterr().out
    assert "DATA LOST" in out and f"bytes {a}-{b}" in out
    assert main(["info", "--quick", str(run)]) == 0  # metadata only: the chunk is not read

    assert main(["recover", str(run)]) == DATA_LOST
    out = capsys.readouterr().out
    assert "DATA LOST" in out and "CRC mismatch" in out
    with open(run / "run.mcap", "rb") as f:  # the recovered file, by the mcap package
        n = sum(1 for _ in make_reader(f).iter_messages(log_time_order=False))
    assert n == sum(len(k) for _, _, k in chunk_keys(clean)) - lost
    with h5py.File(run / "run.h5") as f:
        dmg = f["damage"]
        assert dmg.attrs["frames_lost"] > 0 and dmg["regions"][0, 0] == a
        assert dmg.attrs["seconds_lost"] > 0 and f.attrs["rows"] > 1000

    assert main(["process", str(run)]) == DATA_LOST  # the recovered MCAP lacks that chunk
    out = capsys.readouterr().out
    assert "DATA LOST reading the MCAP" in out and "/damage" in out


def test_clean_process_writes_an_empty_damage_table(live_run: RunDir, tmp_path: Path) -> None:
    run = _copy(live_run, tmp_path)
    assert main(["process", str(run)]) == 0
    (out,) = (run / "processed").iterdir()
    with h5py.File(out) as f:
        assert f["damage"].attrs["frames_lost"] == 0 and f["damage/regions"].shape == (0, 4)


def test_damaged_metadata_records_are_skipped(
    live_run: RunDir, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _copy(live_run, tmp_path)
    mcap = run / "run.mcap"
    data = mcap.read_bytes()
    events = [a for op, a, b in top_records(data) if op == 0x0C and b"rigdaq.event" in data[a:b]]
    _damage(mcap, events[0] + 9 + 4, b"\xff\xfe")  # the name: not UTF-8
    _damage(mcap, data.index(b'{"t_ns"', events[1]), b"{{{{")  # the event's JSON text
    _damage(mcap, events[2] + 1, struct.pack("<Q", 10**15))  # its length field
    assert main(["info", str(run)]) == DATA_LOST
    out = capsys.readouterr().out
    assert "damaged: bytes" in out and "step 1" in out
    assert main(["process", str(run)]) == DATA_LOST  # a lost event may be a tare: never silent
    assert "event records unreadable" in capsys.readouterr().out


def test_damaged_hdf5_is_one_line_naming_the_dataset(
    live_run: RunDir, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _copy(live_run, tmp_path)
    with h5py.File(run / "run.h5") as f:
        offset = f["displacement"].id.get_chunk_info(0).byte_offset
    _damage(run / "run.h5", offset + 10, bytes(64))
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "run.h5:/displacement is damaged" in err and "`rigdaq process`" in err


_LIMITED = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]), int(sys.argv[1])))
from rigdaq.cli import main
sys.exit(main(sys.argv[2:]))
"""


def _limited(limit: int, *args: str) -> subprocess.CompletedProcess[str]:
    """A rigdaq command in a child whose files cannot grow past ``limit`` bytes (EFBIG)."""
    cmd = [sys.executable, "-c", _LIMITED, str(limit), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_failed_recover_leaves_the_run_as_it_was(live_run: RunDir, tmp_path: Path) -> None:
    run = _copy(live_run, tmp_path, crashed=True)
    before = snapshot(run)
    for limit in (300_000, (run / "run.mcap.partial").stat().st_size + 50_000):
        res = _limited(limit, "recover", str(run))
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert snapshot(run) == before  # nothing half-made left, nothing renamed
    res = _limited(1 << 40, "recover", str(run))
    assert res.returncode == 0, res.stdout + res.stderr
    assert (run / "run.mcap").exists() and (run / "run.h5").exists()
    assert (run / "recovery.json").exists() and (run / "run.mcap.partial").exists()


def test_failed_process_leaves_the_run_as_it_was(live_run: RunDir, tmp_path: Path) -> None:
    run = _copy(live_run, tmp_path)
    before = snapshot(run)
    res = _limited(60_000, "process", str(run))
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert snapshot(run) == before
    assert _limited(1 << 40, "process", str(run)).returncode == 0


def test_truncated_inside_a_chunk_keeps_the_chunks_before(live_run: RunDir, tmp_path: Path) -> None:
    run = _copy(live_run, tmp_path, crashed=True)
    mcap = run / "run.mcap.partial"
    clean = mcap.read_bytes()
    a, b = _chunk(mcap, 4)
    os.truncate(mcap, (a + b) // 2)
    keys, reader = read_keys(mcap)
    assert keys == kept_at_least(clean, a, len(clean))
    assert reader.truncated and not reader.damage


def test_recover_killed_while_renaming_is_completed_by_the_next(
    live_run: RunDir, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _copy(live_run, tmp_path, crashed=True)
    assert main(["recover", str(run)]) == 0
    done = snapshot(run)
    # the state a kill -9 leaves after the first rename and the second link (recover_run's
    # journal lists the renames before the first one)
    moves = [["run.h5.recovering", "run.h5"], ["recovery.json.recovering", "recovery.json"],
             ["run.mcap.recovering", "run.mcap"]]  # fmt: skip
    (run / "recovery.commit").write_text(json.dumps(moves))
    os.link(run / "recovery.json", run / "recovery.json.recovering")
    (run / "run.mcap").rename(run / "run.mcap.recovering")
    assert main(["info", "--quick", str(run)]) == 0
    assert "(unfinished)" in capsys.readouterr().out
    assert main(["recover", str(run)]) == 0
    assert "recovered" in capsys.readouterr().out
    assert snapshot(run) == done


@pytest.mark.parametrize("kind", ["topic", "length"])
def test_damaged_channel_record_costs_nothing_in_a_finished_file(
    live_run: RunDir, tmp_path: Path, kind: str
) -> None:
    """The summary's copy of the channels (its CRC checked) stands in for a damaged one."""
    run = _copy(live_run, tmp_path)
    mcap = run / "run.mcap"
    clean = mcap.read_bytes()
    first_chunk = _chunk(mcap, 0)[0]
    (a, _) = next((a, b) for op, a, b in top_records(clean)
                  if op == 0x04 and a < first_chunk and b"/can/rig/rx" in clean[a:b])  # fmt: skip
    if kind == "topic":
        at = clean.index(b"/can/rig/rx", a) + 9
        _damage(mcap, at, b"z")
    else:
        _damage(mcap, a + 1, struct.pack("<Q", 3))
    keys, _ = read_keys(mcap)
    assert keys == read_keys(live_run.mcap)[0]
