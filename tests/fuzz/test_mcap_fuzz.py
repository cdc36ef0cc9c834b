"""An MCAP corruptor: a real recording truncated, bit-flipped, zeroed, overwritten or given a
wrong length field anywhere, then read, recovered and summarised.

Asserted for every example: no traceback (a bad magic is the one clean refusal), no hang
(10 s); nothing invented (every message read is in the undamaged file); nothing valid lost
(every chunk not touched by the damage is read whole, compared with what the ``mcap``
package reads from those chunks); the recovered file opens in the ``mcap`` package's own
reader with exactly the messages kept. Budget: 60 examples, about 20 s here.
"""

from __future__ import annotations

import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from rigdaq.config import load_rig
from rigdaq.errors import RecordingError
from rigdaq.record.recover import recover_mcap
from rigdaq.record.run import run_info

from ..record.conftest import RIG, record_live
from ..record.damage_tools import chunk_keys, read_keys, top_records
from .conftest import no_hang


@dataclass(frozen=True)
class Clean:
    """The undamaged recording: bytes, top-level records, each chunk's messages, all of them."""

    data: bytes
    records: list[tuple[int, int, int]]
    chunks: list[tuple[int, int, set[tuple[str, int]]]]
    keys: set[tuple[str, int]]

    def kept(self, lo: int, hi: int) -> set[tuple[str, int]]:
        """The messages of every chunk not touching bytes [lo, hi)."""
        return set().union(*(k for a, b, k in self.chunks if b <= lo or a >= hi))


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> Clean:
    run = record_live(load_rig(RIG), tmp_path_factory.mktemp("recordings"), samples=2000)
    data = run.mcap.read_bytes()
    return Clean(data, top_records(data), chunk_keys(data), read_keys(run.mcap)[0])


KINDS = ("truncate", "flip", "zero", "random", "length")


@dataclass(frozen=True)
class Corruption:
    """Damage of bytes [lo, hi): ``kind`` with its argument (a bit, a length, a fill)."""

    kind: str
    lo: int
    hi: int
    arg: Any


def _corruption(clean: Clean, kind: str, where: float, extent: int, arg: Any) -> Corruption:
    """Place a drawn damage in the file (drawn as fractions, so draws depend on nothing)."""
    size = len(clean.data)
    if kind == "length":
        _, start, _ = clean.records[1 + int(where * (len(clean.records) - 1))]
        return Corruption(kind, start, start + 9, arg[0])
    lo = 8 + int(where * (size - 8))
    hi = {"truncate": size, "flip": lo + 1}.get(kind, min(size, lo + extent))
    return Corruption(kind, lo, hi, arg[1] if kind == "flip" else arg[2])


def _apply(data: bytes, c: Corruption) -> bytes:
    kind, lo, hi, arg = c.kind, c.lo, c.hi, c.arg
    if kind == "truncate":
        return data[:lo]
    if kind == "flip":
        return data[:lo] + bytes([data[lo] ^ (1 << arg)]) + data[hi:]
    if kind == "length":
        return data[: lo + 1] + struct.pack("<Q", arg) + data[lo + 9 :]
    fill = bytes(hi - lo) if kind == "zero" else (arg * (1 + (hi - lo) // 16))[: hi - lo]
    return data[:lo] + fill + data[hi:]


def _mcap_messages(path: Path) -> int:
    """Messages of a file by the ``mcap`` package's reader (its summary, checked whole)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    return int(summary.statistics.message_count)


@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(KINDS),
    where=st.floats(0.0, 1.0, exclude_max=True),
    extent=st.integers(1, 70_000),
    arg=st.tuples(
        st.one_of(st.integers(0, 2**64 - 1), st.integers(0, 1 << 21)),
        st.integers(0, 7),
        st.binary(min_size=16, max_size=16),
    ),
)
def test_corrupted_recording_keeps_every_intact_chunk(
    clean: Clean, tmp_path: Path, kind: str, where: float, extent: int, arg: Any
) -> None:
    c = _corruption(clean, kind, where, extent, arg)
    work = Path(tempfile.mkdtemp(dir=tmp_path))
    damaged = work / "run.mcap.partial"
    damaged.write_bytes(_apply(clean.data, c))
    lo, hi = c.lo, c.hi
    with no_hang(10.0):
        keys, reader = read_keys(damaged)
        report = recover_mcap(damaged, work / "recovered.mcap")
        run_info(work, verify=True)
    assert keys <= clean.keys  # nothing invented
    assert keys >= clean.kept(lo, hi), (c, reader.damage)  # channels: the summary's copy
    assert report.messages == len(keys) == _mcap_messages(work / "recovered.mcap")


def test_bad_magic_is_a_clean_refusal(clean: Clean, tmp_path: Path) -> None:
    bad = tmp_path / "run.mcap"
    bad.write_bytes(b"\x00" * 8 + clean.data[8:])
    with pytest.raises(RecordingError, match="not an MCAP file"):
        read_keys(bad)
