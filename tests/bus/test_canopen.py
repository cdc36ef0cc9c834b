"""CANopen nodes of a rig file on the virtual bus: EDS mapping as messages of the block decoder
(checked against canopen's own PDO packing), the master's SDO mapping read and write, NMT start
and stop, heartbeat loss and EMCY in link health, and rigdaq producing the SYNC a served node
answers in real time."""

from __future__ import annotations

import functools
import itertools
import threading
import time

import canopen
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.bus.acquire import Acquisition
from rigdaq.bus.open import open_bus
from rigdaq.canmodel.pdo import read_eds
from rigdaq.config import load_rig
from rigdaq.config.can import on_channel
from rigdaq.errors import BusError, ConfigError
from rigdaq.sim.canopen_node import SimulatedNode, main, pattern

from ..canopen_rig import EDS, FAST_HEARTBEAT, RIG, ROOT, write_rig

_ids = itertools.count()


@pytest.fixture
def channel(request: pytest.FixtureRequest) -> str:
    return f"co-{request.node.name}-{next(_ids)}"


def test_eds_mapping_becomes_tpdo_messages_bound_to_the_channels() -> None:
    rig = load_rig(RIG)
    bus = rig.can.bus("rig")
    assert [n.name for n in bus.canopen] == ["AMP1", "AMP2"]
    amp1 = bus.canopen[0]
    assert [t.describe() for t in amp1.tpdos] == [
        "TPDO1 0x181 type 1 [0x9130sub1:32, 0x9130sub2:32]",
        "TPDO2 0x281 type 1 [0x9130sub3:32, 0x9130sub4:32]",
        "TPDO3 0x381 type 1 [0x9130sub5:32, 0x9130sub6:32]",
        "TPDO4 disabled",
    ]
    l5 = rig.can.channel("L5")
    assert (l5.message, l5.signal) == ("AMP1_TPDO3", "AI_Input_PV_5")
    assert rig.can.channel("L9").message == "AMP2_TPDO2"
    # unit mV/V from the EDS: a bridge ratio, 1e-3 V/V a unit
    assert l5.input.quantity == "ratio" and l5.input.gain == pytest.approx(1e-3)
    layout = bus.codec().resolve("AMP2_TPDO2")
    assert layout.ident == (0x282, False) and layout.length == 8
    assert bus.framing("AMP2_TPDO2") == ("sync", "SYNC")
    for service in ("AMP1_HEARTBEAT", "AMP2_EMCY", "AMP1_SDO_TX", "NMT"):
        bus.codec().resolve(service)


@functools.cache
def _amp1():
    node = canopen.LocalNode(1, str(EDS))
    canopen.Network().add_node(node)
    node.tpdo.read(from_od=True)
    return load_rig(RIG).can.bus("rig").codec(), node


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-(2**31), 2**31 - 1), min_size=6, max_size=6))
def test_block_decoder_reads_pdos_as_canopen_packs_them(raw) -> None:
    dec, node = _amp1()
    for number in (1, 2, 3):
        pdo = node.tpdo[number]
        for var in pdo.map:
            var.raw = raw[var.subindex - 1]
        data = np.frombuffer(bytes(pdo.data), np.uint8)[None, :]
        values = dec.decode_message(f"AMP1_TPDO{number}", data)
        assert dec.resolve(f"AMP1_TPDO{number}").frame_id == pdo.cob_id
        for k in (2 * number - 1, 2 * number):
            assert values[f"AI_Input_PV_{k}"][0] == raw[k - 1] * 1e-6


@pytest.mark.parametrize(
    ("replace", "key", "expected"),
    [
        ({"signal: AI_Input_PV_1}": "signal: AI_Input_PV_9}"}, "L1.signal", "AI_Input_PV_6"),
        ({"{id: 2, eds": "{id: 1, eds"}, "AMP2.id", "no other node"),
        ({"{id: 2, eds": "{id: 200, eds"}, "AMP2.id", "1..127"),
        ({"heartbeat_timeout: 1 s}": "heartbeat_timeout: 50 ms}"}, "heartbeat_timeout", "longer"),
        ({"{id: 1, eds": "{id: 1, mapping: copy, eds"}, "mapping", "read, write"),
    ],
)
def test_bad_canopen_settings_are_one_line_errors(tmp_path, replace, key, expected) -> None:
    with pytest.raises(ConfigError) as err:
        write_rig(tmp_path, **replace)
    assert key in str(err.value) and expected in str(err.value)
    assert "\n" not in str(err.value)


def test_a_channel_on_an_event_driven_tpdo_is_refused(tmp_path) -> None:
    eds = tmp_path / "event.eds"
    eds.write_text(
        EDS.read_text().replace(
            "[1800sub2]\nParameterName=Transmission type\nObjectType=0x7\nDataType=0x0005\n"
            "AccessType=rw\nDefaultValue=1",
            "[1800sub2]\nParameterName=Transmission type\nObjectType=0x7\nDataType=0x0005\n"
            "AccessType=rw\nDefaultValue=255",
        )
    )
    assert read_eds(eds, 1)[0][0].trans_type == 255
    with pytest.raises(ConfigError, match="transmission type 1"):
        write_rig(tmp_path, **{"{id: 1, eds: " + f"{ROOT}/rigs/amp404.eds": f"{{id: 1, eds: {eds}"})


def test_a_malformed_eds_is_a_one_line_error(tmp_path) -> None:
    bad = tmp_path / "bad.eds"
    for text in ("[1800]\nParameterName=x\n", "[DeviceInfo]\n[1800]\nObjectType=banana\n"):
        bad.write_text(text)
        with pytest.raises(ConfigError) as err:
            read_eds(bad, 1)
        assert "bad.eds" in str(err.value) and "\n" not in str(err.value)


def nodes_on(cfg):
    bus = cfg.bus("rig")
    return {n.name: SimulatedNode(n, open_bus(bus)) for n in bus.canopen}


def test_master_reads_mapping_by_sdo_starts_and_stops_nodes_by_nmt(channel) -> None:
    cfg = on_channel(load_rig(RIG).can, "virtual", channel)
    nodes = nodes_on(cfg)
    try:
        assert {n.state for n in nodes.values()} == {"PRE-OPERATIONAL"}
        acq = Acquisition(cfg, arrival_hints=False).start()
        try:
            assert {n.state for n in nodes.values()} == {"OPERATIONAL"}
            h = acq.health.snapshot()["canopen"]
            assert h["AMP2"]["tpdos"][1] == "TPDO2 0x282 type 1 [0x9130sub3:32, 0x9130sub4:32]"
            assert h["AMP1"]["state"] == "OPERATIONAL" and h["AMP1"]["fault"] is None
            # the heartbeat period was written by SDO: 0x1017 = 100 ms
            assert nodes["AMP1"].local.sdo[0x1017].raw == 100
        finally:
            acq.stop()
        assert {n.state for n in nodes.values()} == {"PRE-OPERATIONAL"}
    finally:
        for n in nodes.values():
            n.close()


def test_a_mapping_other_than_the_eds_is_refused_or_written(tmp_path, channel) -> None:
    cfg = on_channel(load_rig(RIG).can, "virtual", channel)
    nodes = nodes_on(cfg)
    try:
        nodes["AMP2"].local.sdo[0x1A01][0].raw = 1  # TPDO2 carries input 3 only
        with pytest.raises(BusError) as err:
            Acquisition(cfg).start()
        text = str(err.value)
        assert "CANopen node AMP2 (id 2)" in text and "TPDO2 0x282 type 1 [0x9130sub3:32]" in text
        assert "mapping: write" in text
        assert nodes["AMP2"].state == "PRE-OPERATIONAL"
        written = write_rig(tmp_path, **{"{id: 2, eds": "{id: 2, mapping: write, eds"})
        wcfg = on_channel(written.can, "virtual", channel)
        acq = Acquisition(wcfg).start()
        try:
            assert nodes["AMP2"].local.sdo[0x1A01][0].raw == 2
            assert nodes["AMP2"].state == "OPERATIONAL"
        finally:
            acq.stop()
    finally:
        for n in nodes.values():
            n.close()


def test_a_silent_node_is_a_named_bus_error(channel) -> None:
    cfg = on_channel(load_rig(RIG).can, "virtual", channel)
    spec = cfg.bus("rig").canopen[0]
    node = SimulatedNode(spec, open_bus(cfg.bus("rig")))  # AMP2 is absent
    try:
        with pytest.raises(BusError, match=r"CANopen node AMP2 \(id 2\) on bus 'rig'.*SDO"):
            Acquisition(cfg).start()
    finally:
        node.close()


def wait_for(condition, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_emcy_and_heartbeat_loss_reach_link_health(tmp_path, channel) -> None:
    rig = write_rig(tmp_path, **FAST_HEARTBEAT)
    cfg = on_channel(rig.can, "virtual", channel)
    nodes = nodes_on(cfg)
    try:
        with Acquisition(cfg) as acq:
            acq.poll()
            assert acq.health.node_faults == {}
            nodes["AMP1"].emcy(0x5000, 0x01)
            wait_for(lambda: acq.health.node("AMP1").emcy)
            assert acq.health.node("AMP1").emcy[0]["code"] == "0x5000"
            assert acq.health.node_faults["AMP1"].startswith("EMCY 0x5000")
            nodes["AMP2"].silence()
            time.sleep(1.0)
            acq.poll()
            faults = acq.health.node_faults
            assert faults["AMP2"].startswith("heartbeat lost: none for")
            assert acq.health.snapshot()["canopen"]["AMP2"]["heartbeat_lost"] == 1
    finally:
        for n in nodes.values():
            n.close()


def test_rigdaq_produces_the_sync_a_served_node_answers(tmp_path, channel) -> None:
    rig = write_rig(
        tmp_path,
        **{
            # 2 Hz: each TPDO in well before the next SYNC even on a loaded machine (a TPDO
            # after the next SYNC belongs to the next sample in SYNC framing)
            "sample_rate: 500 Hz": "sample_rate: 2 Hz",
            "framing:                          # each": "produce_sync: SYNC\n      framing:  #",
        },
    )
    cfg = on_channel(rig.can, "virtual", channel)
    bus = cfg.bus("rig")
    nodes = nodes_on(cfg)
    try:
        for spec in bus.canopen:
            entries = [e for t in spec.tpdos for e in t.entries]
            nodes[spec.name].serve(
                lambda n, spec=spec, entries=entries: {
                    e.name: pattern(spec.node_id, e.subindex, n) * e.factor for e in entries
                }
            )
        with Acquisition(cfg, horizon=4) as acq:
            time.sleep(5.0)
            got = acq.poll(flush=True).samples
            h = acq.health.snapshot()
    finally:
        for n in nodes.values():
            n.close()
    # only the cells: ACTUATOR_FB is absent here, so every sample lacks its frame
    s = got.sample
    assert s.size >= 8 and np.array_equal(s, np.arange(s[0], s[0] + s.size))
    for cell, (node_id, sub) in {"L1": (1, 1), "L6": (1, 6), "L7": (2, 1), "L13": (2, 6)}.items():
        expected = np.array([pattern(node_id, sub, int(n)) for n in s]) * 1e-6
        assert np.allclose(got.values[cell], expected, rtol=0, atol=1e-9)
    assert h["messages"]["SYNC"] >= s.size and h["duplicate_frames"] == {}
    assert h["missing_frames"].get("rig/AMP1_TPDO1", 0) == 0


def test_the_node_server_program_serves_and_ends_pre_operational(tmp_path, channel, capsys) -> None:
    rig = write_rig(
        tmp_path,
        **{
            "sample_rate: 500 Hz": "sample_rate: 5 Hz",
            "framing:                          # each": "produce_sync: SYNC\n      framing:  #",
        },
    )
    cfg = on_channel(rig.can, "virtual", channel)
    got: dict[str, object] = {}
    # the acquisition starts once every node has sent its boot-up message (not after a fixed
    # wait: the program loads the rig file first, which on a loaded machine took longer than
    # the half second once waited here, and the master's SDO read then timed out)
    boot_ids = {0x700 + n.node_id for n in cfg.bus("rig").canopen}
    listener = open_bus(cfg.bus("rig"))

    def acquire() -> None:
        try:
            deadline = time.monotonic() + 30.0
            while boot_ids and time.monotonic() < deadline:
                msg = listener.recv(0.1)
                if msg is not None:
                    boot_ids.discard(msg.arbitration_id)
        finally:
            listener.shutdown()
        with Acquisition(cfg, horizon=4) as acq:
            time.sleep(2.0)
            got["samples"] = acq.poll(flush=True).samples

    thread = threading.Thread(target=acquire)
    thread.start()
    argv = [str(tmp_path / "rig.yaml"), "--interface", "virtual", "--channel", channel]
    assert main([*argv, "--seconds", "6"]) == 0
    thread.join()
    assert not boot_ids  # every node booted
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "serving AMP1, AMP2"
    assert out[1].startswith("AMP1 PRE-OPERATIONAL after ") and out[1].endswith(" SYNC")
    s = got["samples"]
    assert s.sample.size >= 5
    assert np.allclose(s.values["L13"], [pattern(2, 6, int(n)) * 1e-6 for n in s.sample])
