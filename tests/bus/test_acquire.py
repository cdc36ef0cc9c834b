"""Live acquisition on python-can's virtual bus: faults counted, nothing valid lost."""

from __future__ import annotations

import dataclasses
import time

import can
import numpy as np
import pytest

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.open import open_bus, open_buses
from rigdaq.bus.ring import FrameRing
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.config.can import BusConfig
from rigdaq.errors import BusError

from .conftest import BRIDGES, FD_DBC, fd_config, fd_frames, interleave, sample_frames


def _wait(pred, timeout: float = 5.0) -> None:
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise TimeoutError("condition not reached")
        time.sleep(0.005)


def _collect(acq: Acquisition, frames_expected: int):
    _wait(lambda: acq.health.bus("rig").frames >= frames_expected)
    blocks = [acq.poll(), acq.poll(flush=True)]
    from rigdaq.bus.align import SampleBlock

    return SampleBlock.concatenate([b.samples for b in blocks], acq.columns)


@pytest.fixture
def tx(channel):
    with can.Bus(interface="virtual", channel=channel, ignore_config=True) as bus:
        yield bus


def test_clean_stream_decoded_completely(config, tx, encoder) -> None:
    frames = sample_frames(encoder, np.arange(4000, 4300))
    with Acquisition(config) as acq:
        for m in interleave(frames, encoder):
            tx.send(m)
        s = _collect(acq, 7 * 300)
    assert len(s) == 300 and s.complete.all()
    assert s.sample.tolist() == list(range(4000, 4300))
    np.testing.assert_allclose(s["L3"], frames["BRIDGE_F2"][1]["ch_a"], rtol=1e-12)
    snap = acq.health.snapshot()
    assert snap["frames_lost"] == 0 and snap["samples_complete"] == 300
    assert snap["messages"]["BRIDGE_R3"] == 300
    assert s["ACTUATOR_FB.ready"].tolist() == [1.0] * 300


def test_each_fault_counted_and_nothing_valid_lost(config, tx, encoder) -> None:
    n = 200
    frames = sample_frames(encoder, np.arange(n))
    msgs = list(interleave(frames, encoder))
    dropped = set(range(10, 70, 7))  # indices of frames never sent
    with Acquisition(config) as acq:
        sent = 0
        for i, m in enumerate(msgs):
            if i in dropped:
                continue
            tx.send(m)
            sent += 1
            if i == 100:
                tx.send(can.Message(arbitration_id=0x101, data=bytes(6), is_extended_id=False))
                tx.send(can.Message(arbitration_id=0x7AB, data=bytes(8), is_extended_id=False))
                tx.send(can.Message(arbitration_id=0x7AB, data=bytes(2), is_extended_id=False))
                ctrl = can.Message(
                    is_error_frame=True,
                    arbitration_id=0x004,
                    data=bytes([0, 0x01, 0, 0, 0, 0, 0, 0]),
                )
                tx.send(ctrl)
                tx.send(can.Message(is_error_frame=True, arbitration_id=0x020, data=bytes(8)))
                sent += 5
        s = _collect(acq, sent)
    h = acq.health
    b = h.bus("rig")
    assert b.frames == sent
    assert h.wrong_dlc == {"BRIDGE_F1": 1}
    assert h.unknown_ids == {0x7AB: 2}
    assert b.error_frames == 2
    assert b.error_classes == {"controller": 1, "no_ack": 1}
    assert b.controller_status == {"rx_overflow": 1}
    # the dropped frames show as counter gaps of exactly their messages
    names = list(frames)
    lost: dict[str, int] = {}
    for i in dropped:
        key = f"rig/{names[i % 7]}"
        lost[key] = lost.get(key, 0) + 1
    assert h.missing_frames == lost
    assert h.samples_incomplete == len(dropped) and h.samples_lost == 0
    # every valid frame delivered: complete samples equal what was sent
    assert len(s) == n
    good = s.complete
    np.testing.assert_allclose(s["L1"][good], frames["BRIDGE_F1"][1]["ch_a"][good], rtol=1e-12)
    assert b.buffer_full == 0


def test_flags_counted(config, tx, encoder) -> None:
    data = encoder.encode(
        "BRIDGE_R2", {"counter": [0, 1, 2], "overload_a": [0, 1, 1], "fault_b": [1, 0, 0]}
    )
    with Acquisition(config) as acq:
        for row in data:
            tx.send(can.Message(arbitration_id=0x112, data=row.tobytes(), is_extended_id=False))
        s = _collect(acq, 3)
    assert acq.health.flags == {"BRIDGE_R2.overload_a": 2, "BRIDGE_R2.fault_b": 1}
    assert s["BRIDGE_R2.overload_a"].tolist() == [0, 1, 1] and not s.complete.any()


def test_bus_off_reopens_and_continues(config, tx, encoder) -> None:
    frames = sample_frames(encoder, np.arange(100))
    msgs = list(interleave(frames, encoder))
    with Acquisition(config, reopen_delay=0.01) as acq:
        for m in msgs[:350]:
            tx.send(m)
        tx.send(can.Message(is_error_frame=True, arbitration_id=0x040, data=bytes(8)))
        _wait(lambda: acq.health.bus("rig").reopen_count == 1)
        for m in msgs[350:]:
            tx.send(m)
        s = _collect(acq, 701)
        assert acq.running
    b = acq.health.bus("rig")
    assert b.bus_off_events == 1 and b.reopen_count == 1 and b.stopped is None
    assert b.error_classes == {"bus_off": 1}
    assert len(s) == 100 and s.complete.all()


def test_bus_off_without_reopen_stops_cleanly(config, tx) -> None:
    calls = []

    def opener(cfg: BusConfig) -> can.BusABC:
        calls.append(cfg.name)
        if len(calls) > 1:
            raise BusError("controller cannot be restarted")
        return open_bus(cfg)

    acq = Acquisition(config, opener=opener, max_reopen=2, reopen_delay=0.01).start()
    tx.send(can.Message(is_error_frame=True, arbitration_id=0x040, data=bytes(8)))
    _wait(lambda: not acq.running)
    stopped = acq.health.stopped
    assert "bus-off" in stopped["rig"] and "cannot be restarted" in stopped["rig"]
    assert acq.health.snapshot()["buses"]["rig"]["reopen_count"] == 0
    acq.stop()
    acq.stop()


def test_stalled_consumer_is_counted_loss(config, tx, encoder) -> None:
    msgs = list(interleave(sample_frames(encoder, np.arange(100)), encoder))
    with Acquisition(config, ring_capacity=140) as acq:
        for m in msgs:  # 700 frames, nobody polls
            tx.send(m)
        _wait(lambda: acq.health.bus("rig").frames == 700)
        b = acq.health.bus("rig")
        assert b.buffer_full == 560 and acq.rings["rig"].high_water == 140
        s = acq.poll(flush=True).samples
    assert len(s) == 20 and s.complete.all()
    assert acq.health.frames_lost == 560
    assert acq.health.lost_by_cause == {"counter_gap": 0, "ring_full": 560, "kernel_drop": 0}


def test_ring_drop_and_its_counter_gap_counted_once(config, tx, encoder) -> None:
    """Frames the full ring threw away leave counter gaps once later frames arrive: each lost
    frame is counted once (as ring_full), not again as a gap; a wire loss is a counter gap."""
    first = list(interleave(sample_frames(encoder, np.arange(100)), encoder))
    later = list(interleave(sample_frames(encoder, np.arange(100, 200)), encoder))
    del later[7 * 50 + 2]  # BRIDGE_F3 of sample 150, lost on the wire
    with Acquisition(config, ring_capacity=140) as acq:
        for m in first:  # 700 frames, nobody polls: 560 thrown away
            tx.send(m)
        _wait(lambda: acq.health.bus("rig").frames == 700)
        blocks = [acq.poll().samples]
        for i in range(0, len(later), 70):  # then a consumer that keeps up
            for m in later[i : i + 70]:
                tx.send(m)
            _wait(lambda i=i: acq.health.bus("rig").frames == 700 + min(i + 70, len(later)))
            blocks.append(acq.poll().samples)
        blocks.append(acq.poll(flush=True).samples)
    s = SampleBlock.concatenate(blocks, acq.columns)
    h = acq.health
    ids = [encoder.decoder.message(m).frame_id for m in (*BRIDGES, "ACTUATOR_FB")]
    assert h.bus("rig").ring_dropped == {(fid, False): 80 for fid in ids}
    assert sum(h.missing_frames.values()) == 561  # samples 20..99 (7 frames each) and one
    assert h.lost_by_cause == {"counter_gap": 1, "ring_full": 560, "kernel_drop": 0}
    assert h.frames_lost == 561 and len(s) == 120 and int(np.count_nonzero(~s.complete)) == 1


def test_ring_buffer() -> None:
    r = FrameRing(2)
    m = can.Message()
    assert r.put(m) and r.put(m) and not r.put(m)
    assert r.lost == 1 and len(r.drain(1)) == 1 and len(r.drain()) == 1 and len(r) == 0
    with pytest.raises(ValueError):
        FrameRing(0)


def test_open_errors_and_idempotent_close(config) -> None:
    bad = BusConfig("x", "no-such-interface", "c", 1_000_000, False, config.buses[0].dbc)
    with pytest.raises(BusError, match="no-such-interface"):
        open_bus(bad)
    with open_buses(config) as buses:
        assert set(buses) == {"rig"} and len(buses) == 1
        buses["rig"].send(can.Message(arbitration_id=1))
    buses.close()
    acq = Acquisition(config)
    acq.stop()  # never started: nothing to do
    bad_rig = dataclasses.replace(config, buses=(dataclasses.replace(bad, name="rig"),))
    with pytest.raises(BusError, match="no-such-interface"):
        Acquisition(bad_rig).start()


def test_receive_error_reopens_and_continues(config, tx, encoder) -> None:
    """A python-can error inside recv (here: the bus closed under the receiver) is counted and
    the bus reopened; the thread never dies silently."""
    opened: list[can.BusABC] = []

    def opener(cfg: BusConfig) -> can.BusABC:
        opened.append(open_bus(cfg))
        return opened[-1]

    msgs = list(interleave(sample_frames(encoder, np.arange(10)), encoder))
    with Acquisition(config, opener=opener, reopen_delay=0.01) as acq:
        opened[0].shutdown()
        _wait(lambda: acq.health.bus("rig").reopen_count == 1)
        for m in msgs:
            tx.send(m)
        s = _collect(acq, 70)
        assert acq.running
    b = acq.health.bus("rig")
    assert b.receive_errors == 1 and "closed" in (b.last_error or "")
    assert len(s) == 10 and s.complete.all()


def test_can_fd_frames_decoded_and_short_fd_frames_counted(channel, tx) -> None:
    """A CAN FD bus (rig file ``fd: true``): 64-byte frames carrying all 12 cells decode next
    to classic frames; an FD frame of the wrong length is counted, never half-decoded."""
    encoder = BlockEncoder(FD_DBC)
    frames = fd_frames(encoder, np.arange(4090, 4190))
    msgs = list(interleave(frames, encoder))
    assert msgs[0].is_fd and len(msgs[0].data) == 64 and not msgs[1].is_fd
    with Acquisition(fd_config(channel)) as acq:
        for m in msgs[:100]:
            tx.send(m)
        short = can.Message(arbitration_id=0x110, is_extended_id=False, is_fd=True, data=bytes(48))
        tx.send(short)
        for m in msgs[100:]:
            tx.send(m)
        s = _collect(acq, len(msgs) + 1)
    assert len(s) == 100 and s.complete.all()
    assert s.sample.tolist() == list(range(4090, 4190))
    bridge = frames["BRIDGE_FD"][1]
    for i, cell in enumerate(("L1", "L2", "L3", "L4", "L5", "L6", "L7", "L8", "L9", "L10")):
        np.testing.assert_allclose(s[cell], bridge[f"ch_{i + 1:02d}"], rtol=1e-12)
    np.testing.assert_allclose(s["L13"], bridge["ch_12"], rtol=1e-12)
    np.testing.assert_allclose(s["displacement"], frames["ACTUATOR_FB"][1]["displacement"])
    snap = acq.health.snapshot()
    assert snap["wrong_dlc"] == {"BRIDGE_FD": 1}
    assert snap["messages"]["BRIDGE_FD"] == 100 and snap["frames_lost"] == 0


def test_fd_flags_of_received_frames_kept_for_the_recording(channel, tx, tmp_path) -> None:
    """FD, BRS and ESI of every received frame are in the frame record the recorder takes,
    and in the MCAP it writes."""
    from rigdaq.canmodel.frames import FLAG_BRS, FLAG_ESI, FLAG_FD, Frames
    from rigdaq.record.mcap_reader import McapRunReader
    from rigdaq.record.mcap_writer import FrameRecorder

    sent = [
        can.Message(
            arbitration_id=0x110,
            is_extended_id=False,
            is_fd=True,
            bitrate_switch=True,
            data=bytes(64),
        ),
        can.Message(
            arbitration_id=0x110,
            is_extended_id=False,
            is_fd=True,
            error_state_indicator=True,
            data=bytes(64),
        ),
        can.Message(arbitration_id=0x80, is_extended_id=False, data=bytes(8)),
    ]
    with Acquisition(fd_config(channel)) as acq:
        for m in sent:
            tx.send(m)
        _wait(lambda: acq.health.bus("rig").frames == 3)
        block = acq.poll().frames["rig"]
    assert block.is_fd.tolist() == [True, True, False]
    assert block.brs.tolist() == [True, False, False]
    assert block.esi.tolist() == [False, True, False]
    assert block.flags.tolist() == [FLAG_FD | FLAG_BRS, FLAG_FD | FLAG_ESI, 0]
    assert Frames.concatenate([block, block.take(np.array([0]))]).brs.tolist()[-1]
    with FrameRecorder(tmp_path / "fd.mcap", fsync=False) as rec:
        rec.put_frames("rig", block)
    (run,) = McapRunReader(tmp_path / "fd.mcap").frame_runs()
    for f in ("t_ns", "id", "flags", "dlc", "data"):
        np.testing.assert_array_equal(getattr(run.frames, f), getattr(block, f), err_msg=f)
    for a, b in zip(sent, run.frames.to_messages(), strict=True):
        assert a.equals(b, timestamp_delta=None, check_channel=False)
