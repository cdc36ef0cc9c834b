"""Any DBC on the receive side: per-message counters of any name and width, multiplexed and
float amplifier frames, two messages of one name, faults injected frame by frame."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest

from rigdaq.bus.align import SampleBlock
from rigdaq.bus.samples import SampleDecoder
from rigdaq.canmodel.codec import REASON_NO_SET, REASON_TOO_LONG, BlockDecoder
from rigdaq.canmodel.encoder import BlockEncoder
from rigdaq.canmodel.frames import Frames
from rigdaq.config.can import BusConfig, CanConfig, ChannelSource, SetpointConfig
from rigdaq.errors import ConfigError

# A multiplexed amplifier (two pages of two 24-bit cells, a 16-bit ``seq`` counter), a float
# amplifier (two big-endian float32 in N, an 8-bit ``cnt``), two identical devices sharing one
# message name, a message rigdaq cannot compile, and the setpoint.
AMP_DBC = """VERSION ""
BS_:
BU_: HOST AMP FLT DEV
BO_ 80 SETPOINT: 8 HOST
 SG_ disp_cmd : 0|24@1- (1e-06,0) [0|0] "m" AMP
BO_ 512 AMP_MUX: 8 AMP
 SG_ page M : 0|4@1+ (1,0) [0|15] "" HOST
 SG_ ch_1 m0 : 8|24@1- (1e-9,0) [0|0] "V/V" HOST
 SG_ ch_2 m1 : 8|24@1- (1e-9,0) [0|0] "V/V" HOST
 SG_ seq : 32|16@1+ (1,0) [0|65535] "" HOST
 SG_ fault_x : 48|1@1+ (1,0) [0|1] "" HOST
BO_ 768 FLOAT_AMP: 8 FLT
 SG_ f_1 : 7|32@0- (1,0) [0|0] "N" HOST
 SG_ f_2 : 39|16@0- (1,0) [0|0] "N" HOST
 SG_ cnt : 56|8@1+ (1,0) [0|255] "" HOST
BO_ 1024 DEV: 4 DEV
 SG_ v : 0|16@1- (0.5,0) [0|0] "N" HOST
 SG_ c : 16|8@1+ (1,0) [0|255] "" HOST
BO_ 1025 DEV: 4 DEV
 SG_ v : 0|16@1- (0.25,0) [0|0] "N" HOST
 SG_ c : 16|8@1+ (1,0) [0|255] "" HOST
BO_ 770 WIDE: 16 AMP
 SG_ odd : 4|64@1+ (1,0) [0|0] "" HOST
SIG_VALTYPE_ 768 f_1 : 1;
"""


@pytest.fixture(scope="module")
def dbc(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("dbc") / "amps.dbc"
    path.write_text(AMP_DBC)
    return path


def amp_config(dbc: Path, channels: dict[str, tuple[str, str]], counters=None) -> CanConfig:
    bus = BusConfig(
        "amp", "virtual", "x", 1_000_000, False, dbc, counters=tuple((counters or {}).items())
    )
    chans = tuple(ChannelSource(name, "amp", m, s) for name, (m, s) in channels.items())
    return CanConfig((bus,), chans, SetpointConfig("amp", "SETPOINT", 500.0), 500.0)


CHANNELS = {
    "L1": ("AMP_MUX", "ch_1"),
    "L2": ("AMP_MUX", "ch_2"),
    "F1": ("FLOAT_AMP", "f_1"),
    "F2": ("FLOAT_AMP", "f_2"),
    "A": ("DEV@0x400", "v"),
    "B": ("0x401", "v"),
}
COUNTERS = {
    "AMP_MUX[page=0]": "seq",
    "AMP_MUX[page=1]": "seq",
    "FLOAT_AMP": "cnt",
    "DEV@0x400": "c",
    "DEV@0x401": "c",
}


def frames(enc: BlockEncoder, samples: np.ndarray, rng: np.random.Generator) -> tuple[list, dict]:
    """python-can frames of every device for the given sample numbers, and the values sent."""
    n = samples.size
    vals = {
        "L1": np.round(rng.uniform(-3e-3, 3e-3, n), 9),
        "L2": np.round(rng.uniform(-3e-3, 3e-3, n), 9),
        "F1": rng.normal(0, 1e3, n).astype(np.float32).astype(np.float64),
        "F2": np.round(rng.uniform(-3e4, 3e4, n)),
        "A": np.round(rng.uniform(-1e3, 1e3, n)) / 2,
        "B": np.round(rng.uniform(-1e3, 1e3, n)) / 4,
    }
    data = {
        "AMP_MUX[page=0]": enc.encode(
            "AMP_MUX[page=0]", {"ch_1": vals["L1"], "seq": samples % 65536}
        ),
        "AMP_MUX[page=1]": enc.encode(
            "AMP_MUX[page=1]", {"ch_2": vals["L2"], "seq": samples % 65536}
        ),
        "FLOAT_AMP": enc.encode(
            "FLOAT_AMP", {"f_1": vals["F1"], "f_2": vals["F2"], "cnt": samples % 256}
        ),
        "DEV@0x400": enc.encode("DEV@0x400", {"v": vals["A"], "c": samples % 256}),
        "DEV@0x401": enc.encode("DEV@0x401", {"v": vals["B"], "c": samples % 256}),
    }
    out = []
    for i in range(n):
        for key, d in data.items():
            lay = enc.decoder.layouts[key]
            out.append(
                can.Message(
                    timestamp=samples[i] / 500.0,
                    arbitration_id=lay.frame_id,
                    is_extended_id=lay.is_extended,
                    data=d[i].tobytes(),
                )
            )
    return out, vals


def test_counters_of_any_name_and_width_align_every_device(dbc) -> None:
    dec = SampleDecoder(amp_config(dbc, CHANNELS, COUNTERS), arrival_hints=False)
    assert dec.aligner.member_bits == (16, 16, 8, 8, 8)
    assert "amp/AMP_MUX[page=0].page" not in dec.columns  # the selector is no column
    enc = BlockEncoder(dbc)
    msgs, vals = frames(enc, np.arange(250, 900), np.random.default_rng(0))
    s = dec.process({"amp": Frames.from_messages(msgs)}, flush=True)
    assert len(s) == 650 and s.complete.all()
    assert s.sample.tolist() == list(range(250, 900))  # the 8-bit counters wrapped twice
    for col, v in vals.items():
        np.testing.assert_allclose(s[col], v, rtol=1e-12, atol=0)
    h = dec.health.snapshot()
    assert h["frames_lost"] == 0 and h["unknown_ids"] == {} and h["rejected_frames"] == {}


def test_faults_counted_once_in_every_framing(dbc) -> None:
    """Lost, duplicate, late, bad-multiplexer, over-long and unknown frames, each counted."""
    dec = SampleDecoder(amp_config(dbc, CHANNELS, COUNTERS), horizon=8, arrival_hints=False)
    enc = BlockEncoder(dbc)
    msgs, _ = frames(enc, np.arange(200), np.random.default_rng(1))
    per = 5  # frames per sample
    lost = msgs.pop(50 * per + 2)  # FLOAT_AMP of sample 50
    assert lost.arbitration_id == 768
    msgs.insert(60 * per, msgs[60 * per])  # (one frame popped before) page 1 of sample 60 twice
    late = msgs.pop(100 * per + 3)  # DEV@0x400 of sample 100 ...
    msgs.insert(150 * per, late)  # ... arrives 50 samples late
    bad_page = can.Message(arbitration_id=512, is_extended_id=False, data=bytes([7]) + bytes(7))
    too_long = can.Message(arbitration_id=768, is_extended_id=False, is_fd=True, data=bytes(64))
    unknown = can.Message(arbitration_id=0x7EE, is_extended_id=False, data=bytes(8))
    wide = can.Message(arbitration_id=770, is_extended_id=False, data=bytes(8))
    msgs[120 * per : 120 * per] = [bad_page, too_long, unknown, wide]
    blocks = [
        dec.process({"amp": Frames.from_messages(msgs[i : i + 35])})
        for i in range(0, len(msgs), 35)
    ]
    s = SampleBlock.concatenate([*blocks, dec.flush()], dec.columns)
    h = dec.health.snapshot()
    assert len(s) == 200 and int(np.count_nonzero(~s.complete)) == 2
    assert h["missing_frames"] == {"amp/FLOAT_AMP": 1, "amp/DEV@0x400": 1}
    assert h["duplicate_frames"] == {"amp/AMP_MUX[page=1]": 1}
    assert h["late_frames"] == {"amp/DEV@0x400": 1}
    assert h["unknown_ids"] == {"0x7EE": 1}
    wide_reason = BlockDecoder(dbc).compiled.unsupported["WIDE"]
    assert h["rejected_frames"] == {
        f"AMP_MUX: {REASON_NO_SET}": 1,
        f"FLOAT_AMP: {REASON_TOO_LONG}": 1,
        f"WIDE: {wide_reason}": 1,
    }
    assert h["flags"] == {}
    assert h["frames_lost"] == 2


def test_refusals_name_the_message_and_the_reason(dbc) -> None:
    with pytest.raises(ConfigError, match="DEV@0x400, DEV@0x401"):
        SampleDecoder(amp_config(dbc, {"A": ("DEV", "v")}, COUNTERS))
    with pytest.raises(ConfigError, match=r"WIDE.*spans more than 8 bytes"):
        SampleDecoder(amp_config(dbc, {"W": ("WIDE", "odd")}))
    with pytest.raises(ConfigError, match="counter"):  # FLOAT_AMP's counter is ``cnt``
        SampleDecoder(amp_config(dbc, {"F1": ("FLOAT_AMP", "f_1")}))
    with pytest.raises(ConfigError, match="raw integer"):
        SampleDecoder(amp_config(dbc, {"F1": ("FLOAT_AMP", "f_1")}, {"FLOAT_AMP": "f_1"}))


# A counter-less amplifier (4 x int16 big-endian, mV/V), a float amplifier released by a SYNC
# frame without data (id 0x80), and the SYNC message itself.
CLOCK_DBC = """VERSION ""
BS_:
BU_: HOST AMP4 FLT
BO_ 80 SETPOINT: 8 HOST
 SG_ disp_cmd : 0|24@1- (1e-06,0) [0|0] "m" AMP4
BO_ 128 SYNC: 0 HOST
BO_ 385 AMP4: 8 AMP4
 SG_ c1 : 7|16@0- (0.0001,0) [0|0] "mV/V" HOST
 SG_ c2 : 23|16@0- (0.0001,0) [0|0] "mV/V" HOST
 SG_ c3 : 39|16@0- (0.0001,0) [0|0] "mV/V" HOST
 SG_ c4 : 55|16@0- (0.0001,0) [0|0] "mV/V" HOST
BO_ 386 FLT_A: 8 FLT
 SG_ f1 : 0|32@1- (1,0) [0|0] "N" HOST
 SG_ f2 : 32|32@1- (1,0) [0|0] "N" HOST
SIG_VALTYPE_ 386 f1 : 1;
SIG_VALTYPE_ 386 f2 : 1;
"""


@pytest.fixture(scope="module")
def clock_dbc(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("dbc") / "clock.dbc"
    path.write_text(CLOCK_DBC)
    return path


def _block(msgs: list[can.Message], step: int, dec: SampleDecoder) -> SampleBlock:
    out = [
        dec.process({"amp": Frames.from_messages(msgs[i : i + step])})
        for i in range(0, len(msgs), step)
    ]
    return SampleBlock.concatenate([*out, dec.flush()], dec.columns)


def test_sync_framing_with_faults(clock_dbc) -> None:
    """Each sample is what arrives between two SYNC frames; a frame before the first SYNC is
    counted, a missing frame is a gap, a repeated one a duplicate."""
    bus = BusConfig("amp", "virtual", "x", 1_000_000, False, clock_dbc, syncs=(("FLT_A", "SYNC"),))
    cfg = CanConfig(
        (bus,),
        (ChannelSource("F1", "amp", "FLT_A", "f1"), ChannelSource("F2", "amp", "FLT_A", "f2")),
        SetpointConfig("amp", "SETPOINT", 500.0),
        500.0,
    )
    dec = SampleDecoder(cfg, horizon=8)
    assert dec.aligner.member_bits == (62,)
    enc = BlockEncoder(clock_dbc)
    n = 300
    f1 = np.arange(n, dtype=np.float64) * 0.5
    data = enc.encode("FLT_A", {"f1": f1, "f2": -f1})
    msgs = [can.Message(arbitration_id=386, is_extended_id=False, data=data[0].tobytes())]
    for i in range(n):
        msgs.append(can.Message(arbitration_id=0x80, is_extended_id=False, data=b""))
        if i != 120:  # lost
            msgs.append(
                can.Message(arbitration_id=386, is_extended_id=False, data=data[i].tobytes())
            )
        if i == 200:  # sent twice
            msgs.append(msgs[-1])
    s = _block(msgs, 25, dec)
    h = dec.health.snapshot()
    assert s.sample.tolist() == [i for i in range(n) if i != 120]
    np.testing.assert_array_equal(s["F1"], np.delete(f1, 120))
    np.testing.assert_array_equal(s["F2"], -np.delete(f1, 120))
    assert h["samples_lost"] == 1 and h["missing_frames"] == {"amp/FLT_A": 1}
    assert h["duplicate_frames"] == {"amp/FLT_A": 1}
    assert h["rejected_frames"] == {"FLT_A: before the first SYNC": 1}
    assert h["messages"]["SYNC"] == n and h["frames_lost"] == 1


def test_time_framing_follows_drift_and_detects_faults(clock_dbc) -> None:
    """A counter-less amplifier whose clock runs 80 ppm fast, with arrival jitter of a quarter
    period: every frame is placed on its sample, the drift is estimated, and a missing, an
    extra and a late frame are each counted."""
    bus = BusConfig("amp", "virtual", "x", 1_000_000, False, clock_dbc, timed=("AMP4",))
    chans = tuple(ChannelSource(f"L{i}", "amp", "AMP4", f"c{i}") for i in range(1, 5))
    dec = SampleDecoder(
        CanConfig((bus,), chans, SetpointConfig("amp", "SETPOINT", 500.0), 500.0), horizon=16
    )
    enc = BlockEncoder(clock_dbc)
    rng = np.random.default_rng(3)
    n = 5000  # 10 s: the drift alone moves the last frame 0.4 periods
    raw = rng.integers(-30000, 30000, (n, 4))
    data = enc.encode("AMP4", {f"c{i + 1}": raw[:, i] for i in range(4)}, scaling=False)
    t = 100.0 + np.arange(n) * (1 + 80e-6) / 500.0 + rng.uniform(-0.25, 0.25, n) / 500.0
    frames = [(t[i], data[i]) for i in range(n) if i != 2500]  # lost
    frames.insert(3010, (t[3005] + 0.1 / 500, data[3005]))  # extra, in sample 3005's block
    late = frames.pop(4000)  # arrives 40 samples after its time: emitted without it
    frames.insert(4040, late)
    msgs = [
        can.Message(timestamp=ts, arbitration_id=385, is_extended_id=False, data=d.tobytes())
        for ts, d in frames
    ]
    s = _block(msgs, 40, dec)
    h = dec.health.snapshot()
    # sample 4000's only frame came late: that sample is lost, the frame counted late
    assert s.sample.tolist() == [i for i in range(n) if i not in (2500, 4000)]
    assert s.complete.all()
    np.testing.assert_allclose(s["L1"], np.delete(raw[:, 0], [2500, 4000]) * 1e-4, rtol=1e-12)
    np.testing.assert_allclose(s["L4"], np.delete(raw[:, 3], [2500, 4000]) * 1e-4, rtol=1e-12)
    assert h["missing_frames"] == {"amp/AMP4": 2} and h["samples_lost"] == 2
    assert h["duplicate_frames"] == {"amp/AMP4": 1}
    assert h["late_frames"] == {"amp/AMP4": 1}
    assert h["clock_drift_ppm"]["amp/AMP4"] == pytest.approx(80, abs=5)


def test_time_framing_fit_ignores_frames_far_off_the_clock(clock_dbc) -> None:
    """Three frames of a hundred arriving 0.45 periods late (still on their own sample) would
    pull a plain least-squares fit of a 2000 ppm clock by about 700 ppm; left out of the fit,
    the drift is still estimated within 50 ppm, and every frame is placed."""
    bus = BusConfig("amp", "virtual", "x", 1_000_000, False, clock_dbc, timed=("AMP4",))
    chans = tuple(ChannelSource(f"L{i}", "amp", "AMP4", f"c{i}") for i in range(1, 5))
    dec = SampleDecoder(
        CanConfig((bus,), chans, SetpointConfig("amp", "SETPOINT", 10.0), 10.0), horizon=4
    )
    enc = BlockEncoder(clock_dbc)
    n, period = 100, (1 + 2000e-6) / 10.0
    data = enc.encode("AMP4", {f"c{i}": np.arange(n) for i in range(1, 5)}, scaling=False)
    rng = np.random.default_rng(5)
    t = 50.0 + np.arange(n) * period + rng.uniform(-0.01, 0.01, n) * period
    t[[85, 90, 95]] += 0.45 * period
    msgs = [
        can.Message(
            timestamp=t[i], arbitration_id=385, is_extended_id=False, data=data[i].tobytes()
        )
        for i in range(n)
    ]
    s = _block(msgs, 5, dec)
    h = dec.health.snapshot()
    assert s.sample.tolist() == list(range(n)) and h["frames_lost"] == 0
    assert h["clock_drift_ppm"]["amp/AMP4"] == pytest.approx(2000, abs=50)
    k = np.arange(n)
    plain = (np.polyfit(k, t, 1)[0] * 10.0 - 1) * 1e6
    assert abs(plain - 2000) > 300  # what the outliers do to a fit that keeps them


def test_rigdaq_produces_sync_at_the_sample_rate(clock_dbc) -> None:
    """With ``produce_sync``, rigdaq sends the SYNC; a node answering each SYNC with its
    float frame gives complete samples, numbered by the SYNC frames."""
    import threading
    import time

    from rigdaq.bus.acquire import Acquisition

    channel = "rigdaq-test-sync-producer"
    bus = BusConfig(
        "amp",
        "virtual",
        channel,
        1_000_000,
        False,
        clock_dbc,
        syncs=(("FLT_A", "SYNC"),),
        produce_sync="SYNC",
    )
    chans = (ChannelSource("F1", "amp", "FLT_A", "f1"),)
    cfg = CanConfig((bus,), chans, SetpointConfig("amp", "SETPOINT", 25.0), 25.0)
    enc = BlockEncoder(clock_dbc)
    stop = threading.Event()
    answered: list[float] = []

    def node() -> None:  # an amplifier releasing one frame per SYNC
        with can.Bus(interface="virtual", channel=channel, ignore_config=True) as b:
            while not stop.is_set():
                msg = b.recv(0.05)
                if msg is not None and msg.arbitration_id == 0x80:
                    value = float(len(answered))
                    data = enc.encode("FLT_A", {"f1": value, "f2": 0.0})[0].tobytes()
                    b.send(can.Message(arbitration_id=386, is_extended_id=False, data=data))
                    answered.append(value)

    t = threading.Thread(target=node, daemon=True)
    t.start()
    time.sleep(0.1)
    t0 = time.monotonic()
    with Acquisition(cfg) as acq:  # 25 Hz: a 40 ms slot for the node's answer
        time.sleep(1.0)
        blocks = [acq.poll().samples]
    elapsed = time.monotonic() - t0
    stop.set()
    t.join()
    blocks.append(acq.poll(flush=True).samples)
    s = SampleBlock.concatenate(blocks, acq.columns)
    h = acq.health.snapshot()
    assert 0.5 * 25 <= h["messages"]["SYNC"] <= 1.2 * 25 * elapsed + 2  # a shared machine
    # every sample the node answered before the acquisition stopped, numbered by its SYNC
    assert 10 <= len(s) <= h["messages"]["SYNC"] and s.sample[0] == 0 and s.complete.all()
    np.testing.assert_array_equal(s["F1"], s.sample.astype(float))
