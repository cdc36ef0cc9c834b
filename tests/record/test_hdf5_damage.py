"""A damaged run.h5 is refused in one line naming the file and what could not be read, by
every command that reads it (info, report, fit, process's catalog index, export): never a
traceback. Bytes are inverted at seeded places: HDF5 object headers, heaps, /meta texts, data."""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import h5py
import pytest

from rigdaq.cli import main

from ..report.conftest import SEQUENCE
from ..virtual_run import record_virtual_run

COMMANDS = ("info", "report", "fit", "process", "export")


def _objects(path: Path) -> list[int]:
    """File offsets of every object header and contiguous dataset body of a run file."""
    out: list[int] = []
    with h5py.File(path) as f:

        def visit(_: str, obj: object) -> None:
            out.append(h5py.h5o.get_info(obj.id).addr)  # type: ignore[attr-defined]
            if isinstance(obj, h5py.Dataset) and obj.id.get_offset() is not None:
                out.append(obj.id.get_offset())

        f.visititems(visit)
    return sorted(out)


@pytest.fixture(scope="module")
def virtual_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A virtual-rig run that every command reads (report and fit need a signal step)."""
    base = tmp_path_factory.mktemp("hdf5-damage")
    return record_virtual_run(base, SEQUENCE, "rigdaq-test-hdf5-damage", root=base / "runs")


def _run_all(run: Path, capsys: pytest.CaptureFixture[str]) -> dict[str, tuple[int, str]]:
    """Each command's exit status and last stderr line; none may take a traceback."""
    quick = ["--model", "elastic-linear", "--bootstrap", "0", "--force"]
    extra = {
        "report": [*quick, "--out", str(run / "report")],
        "fit": quick,
        "export": ["--format", "csv"],
    }
    out = {}
    for cmd in COMMANDS:
        status = main([cmd, str(run), *extra.get(cmd, [])])
        err = capsys.readouterr().err.strip().splitlines()
        assert status in (0, 2, 3), (cmd, status, err)
        if status == 2:
            assert err[-1].startswith(f"rigdaq {cmd}: error: "), (cmd, err)
        out[cmd] = (status, err[-1] if err else "")
    return out


def _invert(path: Path, start: int, n: int = 200) -> None:
    data = bytearray(path.read_bytes())
    for i in range(start, min(start + n, len(data))):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def test_a_clean_run_file_reads_in_every_command(
    virtual_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    shutil.copytree(virtual_run, run)
    assert {cmd: status for cmd, (status, _) in _run_all(run, capsys).items()} == dict.fromkeys(
        COMMANDS, 0
    )


@pytest.mark.parametrize("seed", range(8))
def test_inverted_bytes_are_refused_in_one_line(
    virtual_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], seed: int
) -> None:
    rnd = random.Random(seed)
    run = tmp_path / "run"
    shutil.copytree(virtual_run, run)
    h5 = run / "run.h5"
    objects = _objects(h5)
    start = (
        rnd.choice(objects) + rnd.randrange(0, 64) if seed % 3 else rnd.randrange(h5.stat().st_size)
    )
    _invert(h5, start)
    results = _run_all(run, capsys)
    for cmd, (status, err) in results.items():
        if status == 2 and cmd != "info":
            assert str(h5) in err and ("damaged" in err or "not an HDF5" in err), (cmd, err)


def test_a_damaged_metadata_text_is_caught_by_its_sha256(
    virtual_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    shutil.copytree(virtual_run, run)
    h5 = run / "run.h5"
    with h5py.File(h5) as f:
        offset = f["meta/dbc/rig/text"].id.get_offset()
    data = bytearray(h5.read_bytes())
    at = offset + data[offset : offset + 200].index(b"VERSION")
    data[at] ^= 0x20  # 'V' -> 'v': still UTF-8 text, no longer the DBC recorded
    h5.write_bytes(bytes(data))
    assert main(["report", str(run), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert f"{h5}:/meta/dbc/rig/text is damaged (its text does not match its sha256)" in err
