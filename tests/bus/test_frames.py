"""The one frame record (rigdaq.canmodel.frames.Frames): every flag and byte of each frame, from
python-can messages through the MCAP recorder and back, exactly."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigdaq.canmodel.frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    Frames,
    nanoseconds,
    seconds,
)
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.mcap_writer import FrameRecorder

FD_LENGTHS = (*range(9), 12, 16, 20, 24, 32, 48, 64)
T0 = 1_765_674_123_000_000_000


@st.composite
def messages(draw: st.DrawFn) -> can.Message:
    """A frame as it can be on a bus: classic data or remote, error, or CAN FD with BRS/ESI."""
    kind = draw(st.sampled_from(("data", "remote", "error", "fd")))
    extended = draw(st.booleans()) and kind != "error"
    ident = draw(st.integers(0, 0x1FFFFFFF if extended else 0x7FF))
    t = seconds(T0 + draw(st.integers(0, 10**12)))
    if kind == "remote":
        return can.Message(
            timestamp=float(t),
            arbitration_id=ident,
            is_extended_id=extended,
            is_remote_frame=True,
            dlc=draw(st.integers(0, 8)),
        )
    fd = kind == "fd"
    n = draw(st.sampled_from(FD_LENGTHS)) if fd else draw(st.integers(0, 8))
    return can.Message(
        timestamp=float(t),
        arbitration_id=ident,
        is_extended_id=extended,
        is_error_frame=kind == "error",
        is_fd=fd,
        bitrate_switch=fd and draw(st.booleans()),
        error_state_indicator=fd and draw(st.booleans()),
        data=draw(st.binary(min_size=n, max_size=n)),
    )


def _same(a: Frames, b: Frames) -> None:
    for f in ("t_ns", "id", "flags", "dlc", "data"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def _equal_messages(sent: list[can.Message], back: list[can.Message]) -> None:
    assert len(back) == len(sent)
    for a, b in zip(sent, back, strict=True):
        assert a.equals(b, timestamp_delta=0.0), (a, b)
        assert a.dlc == b.dlc and a.is_remote_frame == b.is_remote_frame


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(messages(), min_size=1, max_size=40))
def test_every_flag_round_trips_through_the_mcap(tmp_path: Path, sent: list[can.Message]) -> None:
    """Messages -> frame record -> MCAP (received and sent topics) -> frame record ->
    messages: ids, every flag, DLC, data and the float timestamps come back exactly."""
    frames = Frames.from_messages(sent, width=None)
    _equal_messages(sent, frames.to_messages())
    path = tmp_path / f"f{len(list(tmp_path.iterdir()))}.mcap"
    with FrameRecorder(path, fsync=False) as rec:
        rec.put_frames("rig", frames)
        rec.put_sent("rig", sent)
    runs: dict[str, list[Frames]] = {}
    for run in McapRunReader(path).frame_runs():
        runs.setdefault(run.topic, []).append(run.frames)
    assert set(runs) == {"/can/rig/rx", "/can/rig/tx"}
    for blocks in runs.values():
        back = Frames.concatenate(blocks)
        _same(back, frames)
        _equal_messages(sent, back.to_messages())


def test_flag_bits_and_properties() -> None:
    """Each python-can flag sets its own bit, read back as a bool array."""
    sent = [
        can.Message(arbitration_id=0x1ABCDEF0, is_extended_id=True, data=b"\1"),
        can.Message(arbitration_id=0x12, is_extended_id=False, is_remote_frame=True, dlc=4),
        can.Message(arbitration_id=0x20000004, is_error_frame=True, data=bytes(8)),
        can.Message(arbitration_id=0x110, is_extended_id=False, is_fd=True, data=bytes(12)),
        can.Message(
            arbitration_id=0x111,
            is_extended_id=False,
            is_fd=True,
            bitrate_switch=True,
            error_state_indicator=True,
            data=bytes(64),
        ),
    ]
    f = Frames.from_messages(sent)
    assert f.width == 64  # an FD frame widens the block, its bytes are kept
    assert f.flags.tolist() == [
        FLAG_EXTENDED,
        FLAG_REMOTE,
        FLAG_ERROR | FLAG_EXTENDED,
        FLAG_FD,
        FLAG_FD | FLAG_BRS | FLAG_ESI,
    ]
    assert f.is_extended.tolist() == [True, False, True, False, False]
    assert f.is_remote.tolist() == [False, True, False, False, False]
    assert f.is_error.tolist() == [False, False, True, False, False]
    assert f.is_fd.tolist() == [False, False, False, True, True]
    assert f.brs.tolist() == f.esi.tolist() == [False, False, False, False, True]
    assert f.dlc.tolist() == [1, 4, 8, 12, 64]  # a remote frame keeps its requested length
    assert f.to_messages()[1].data == bytearray()


def test_from_arrays_equals_from_messages() -> None:
    """The array constructor builds the same record as python-can messages give."""
    rng = np.random.default_rng(3)
    n = 50
    t_ns = nanoseconds(seconds(T0 + np.cumsum(rng.integers(1, 10**6, n))))  # float-exact
    ids = rng.integers(0, 0x7FF, n).astype(np.uint32)
    data = rng.integers(0, 256, (n, 8), dtype=np.uint8)
    ext = rng.random(n) < 0.3
    msgs = [
        can.Message(
            timestamp=float(t), arbitration_id=int(i), is_extended_id=bool(e), data=d.tobytes()
        )
        for t, i, e, d in zip(seconds(t_ns), ids, ext, data, strict=True)
    ]
    _same(Frames.from_arrays(t_ns, ids, 8, data, extended=ext), Frames.from_messages(msgs))
    short = Frames.from_arrays(t_ns[:2], ids[:2], [2, 3], data[:2, :3], fd=True, brs=[1, 0])
    assert short.width == 8 and short.data[:, 3:].sum() == 0
    assert short.flags.tolist() == [FLAG_FD | FLAG_BRS, FLAG_FD]


@given(st.integers(-(10**18), 4 * 10**18))
def test_float_seconds_survive_the_ns_record(t_ns: int) -> None:
    """A float timestamp rounded to ns comes back as the same float (one rounding each way)."""
    t = seconds(np.array([t_ns]))
    assert seconds(nanoseconds(t))[0] == t[0]
    assert abs(int(nanoseconds(t)[0]) - t_ns) <= max(1.0, abs(t_ns) * 2.0**-52)


def test_take_and_concatenate_keep_flags() -> None:
    fd = Frames.from_messages(
        [can.Message(arbitration_id=1, is_fd=True, bitrate_switch=True, data=bytes(16))], 64
    )
    classic = Frames.from_messages([can.Message(arbitration_id=2, data=b"\1\2")])
    joined = Frames.concatenate([classic, fd, classic.take(np.array([0]))])
    assert joined.width == 64 and joined.id.tolist() == [2, 1, 2]
    assert joined.brs.tolist() == [False, True, False]
    assert joined.data[0, :2].tolist() == [1, 2] and joined.dlc.tolist() == [2, 16, 2]
    assert len(Frames.concatenate([])) == 0 and Frames.empty(64).width == 64
