"""``rigdaq import --bus BUS=CHANNEL``: each channel of a multi-channel log goes to its own bus,
the channels not given are left out and counted, and a log whose channels are not all placed
is refused naming every channel with its frames. Counts are checked against the log's own,
counted independently (python-can for BLF/ASC, asammdf for the CANedge MF4 files)."""

from __future__ import annotations

import collections
from pathlib import Path

import can
import numpy as np
import pytest

from rigdaq.cli import main
from rigdaq.record.mcap_reader import McapRunReader, read_events

from ..field_data import FIELD_LOGS

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
FIELD = FIELD_LOGS
CSS = sorted(FIELD.glob("css_*.MF4"))


@pytest.fixture(scope="module")
def two_bus_rig(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The spring-only rig with a second bus ``aux`` (its paths made absolute)."""
    rigs = ROOT / "rigs"
    text = RIG.read_text()
    text = text.replace("simulation: sim/", f"simulation: {rigs}/sim/")
    text = text.replace("calibration_dir: ../calibration", f"calibration_dir: {ROOT}/calibration")
    bus = "{interface: virtual, channel: %s, bitrate: 1 Mbit/s, fd: false, dbc: %s}"
    old = "    rig: " + bus % ("rigdaq", "rigdaq.dbc")
    assert old in text
    dbc = rigs / "rigdaq.dbc"
    new = f"    rig: {bus % ('rigdaq', dbc)}\n    aux: {bus % ('aux0', dbc)}"
    path = tmp_path_factory.mktemp("rig") / "two-bus.yaml"
    path.write_text(text.replace(old, new))
    return path


def write_log(path: Path, channels: dict[int, int]) -> None:
    """A log with ``channels[c]`` frames on channel ``c``, interleaved, 2 ms apart."""
    order = [c for c, n in channels.items() for _ in range(n)]
    np.random.default_rng(1).shuffle(order)
    with can.Logger(path) as writer:
        for i, c in enumerate(order):
            data = bytes([i % 256, c, 0, 0, 0, 0, 0, 0])
            m = can.Message(
                timestamp=1_700_000_000 + 0.002 * i, arbitration_id=0x300 + c, data=data, channel=c
            )
            writer.on_message_received(m)


def log_counts(path: Path) -> dict[str, int]:
    """Frames per channel of a python-can log, as python-can itself reads it."""
    return dict(collections.Counter(str(m.channel) for m in can.LogReader(path)))


def mcap_counts(run: Path) -> dict[str, int]:
    """Frames per bus of a run's MCAP, read back."""
    out: dict[str, int] = {}
    for r in McapRunReader(run / "run.mcap").frame_runs():
        out[r.bus] = out.get(r.bus, 0) + len(r.frames)
    return out


def one_run(out: Path) -> Path:
    (run,) = [p for p in out.iterdir() if p.is_dir()]
    return run


def imported(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 0, capsys.readouterr().err
    return capsys.readouterr().out


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_each_channel_of_a_log_goes_to_its_bus_and_the_rest_is_left_out(
    suffix, two_bus_rig, tmp_path, capsys
):
    log = tmp_path / f"three{suffix}"
    write_log(log, {0: 700, 1: 450, 2: 120})
    counts = log_counts(log)
    assert counts == {"0": 700, "1": 450, "2": 120}
    out = tmp_path / "runs"
    argv = ["import", str(log), "--rig", str(two_bus_rig), "--out", str(out)]
    text = imported([*argv, "--bus", "rig=0", "--bus", "aux=1"], capsys)
    run = one_run(out)
    assert mcap_counts(run) == {"rig": counts["0"], "aux": counts["1"]}
    assert "left out (no --bus): channel 2 120 frames" in text
    (event,) = [e for e in read_events(run / "run.mcap") if e["kind"] == "import"]
    assert event["data"]["left_out"] == {"2": 120}
    assert event["data"]["frames"] == {"rig rx": 700, "aux rx": 450}


def test_every_channel_mapped_imports_every_frame(two_bus_rig, tmp_path, capsys):
    log = tmp_path / "three.blf"
    write_log(log, {0: 300, 1: 200, 2: 100})
    out = tmp_path / "runs"
    argv = ["import", str(log), "--rig", str(two_bus_rig), "--out", str(out)]
    text = imported([*argv, "--bus", "rig=0", "--bus", "aux=1", "--bus", "aux=2"], capsys)
    assert mcap_counts(one_run(out)) == {"rig": 300, "aux": 300}
    assert "left out" not in text


@pytest.mark.parametrize("rig", ["one", "two"])
def test_unplaced_channels_are_refused_naming_every_channel_with_its_frames(
    rig, two_bus_rig, tmp_path, capsys
):
    log = tmp_path / "many.asc"
    write_log(log, {c: 10 + c for c in range(12)})
    out = tmp_path / "runs"
    rig_file = RIG if rig == "one" else two_bus_rig
    assert main(["import", str(log), "--rig", str(rig_file), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--bus" in err
    for c in range(12):
        assert f" {c} ({10 + c} frames)" in err, err
    assert not any(out.iterdir())  # nothing of the refused import is left


def test_a_bus_channel_the_log_lacks_is_refused(two_bus_rig, tmp_path, capsys):
    log = tmp_path / "two.asc"
    write_log(log, {0: 5, 1: 6})
    out = tmp_path / "runs"
    argv = ["import", str(log), "--rig", str(two_bus_rig), "--out", str(out), "--bus", "rig=7"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "['7']" in err and "0 (5 frames), 1 (6 frames)" in err
    assert not any(out.iterdir())


def test_a_one_channel_log_on_a_one_bus_rig_maps_itself(tmp_path, capsys):
    log = tmp_path / "one.blf"
    write_log(log, {3: 40})
    out = tmp_path / "runs"
    imported(["import", str(log), "--rig", str(RIG), "--out", str(out)], capsys)
    assert mcap_counts(one_run(out)) == {"rig": 40}


def mf4_counts(path: Path) -> dict[str, int]:
    """CAN frames per bus channel of an MF4, as asammdf reads its bus-logging groups."""
    from asammdf import MDF

    out: collections.Counter[str] = collections.Counter()
    with MDF(path) as mdf:
        for i, group in enumerate(mdf.groups):
            names = {c.name for c in group.channels}
            for kind in ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame"):
                if f"{kind}.BusChannel" in names and group.channel_group.cycles_nr:
                    bus = mdf.get(f"{kind}.BusChannel", i).samples
                    out.update(str(b) for b in bus.tolist())
    return dict(out)


@pytest.mark.skipif(not CSS, reason="field logs absent")
@pytest.mark.parametrize("log", CSS, ids=[p.name for p in CSS])
def test_a_canedge_mf4_maps_each_channel_to_its_bus(log, two_bus_rig, tmp_path, capsys):
    counts = mf4_counts(log)
    buses = dict(zip(sorted(counts), ["rig", "aux"], strict=False))
    assert len(buses) == len(counts)  # one or two channels in these files
    out = tmp_path / "runs"
    argv = ["import", str(log), "--rig", str(two_bus_rig), "--out", str(out)]
    for channel, bus in buses.items():
        argv += ["--bus", f"{bus}={channel}"]
    imported(argv, capsys)
    assert mcap_counts(one_run(out)) == {bus: counts[c] for c, bus in buses.items()}
    if len(counts) > 1:  # on the one-bus rig, channel 2 is left out: never on the rig's bus
        one = tmp_path / "one"
        imported(
            ["import", str(log), "--rig", str(RIG), "--out", str(one), "--bus", "rig=1"], capsys
        )
        run = one_run(one)
        assert mcap_counts(run) == {"rig": counts["1"]}
        (event,) = [e for e in read_events(run / "run.mcap") if e["kind"] == "import"]
        assert event["data"]["left_out"] == {"2": counts["2"]}
