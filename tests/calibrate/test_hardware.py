"""Calibration on the hardware path, as separate processes on the host: ``rigdaq emulate
rigs/calibration.yaml --cell L4`` in one and ``rigdaq calibrate L4`` (no ``--virtual``) in another,
on ``udp_multicast`` (tests/calibrate/hardware.py has the rig file: the procedure of
rigs/calibration.yaml with one check cycle and a short history, at 50 Hz, the simulated
actuator's watchdogs ``HOST_SCALE`` times the real ones as in tests/contract.py).

A normal calibration recovers the emulated cell's E and ends in hold; a killed emulator fails it
(exit status 2) with its run finished and kept and the calibration record untouched; a stalled
rigdaq trips the actuator on its counter watchdog, and the session is refused, not fitted."""

from __future__ import annotations

import time

import can
import numpy as np
import pytest

from rigdaq.calibrate.busbench import BusBench
from rigdaq.calibrate.phases import Phase
from rigdaq.config.calibration import load_calibration
from rigdaq.config.calrig import load_calibration_rig
from rigdaq.errors import CalibrationError, ConfigError
from rigdaq.record.mcap_reader import McapRunReader, read_events, read_metadata

from ..contract import HOST_SCALE, Emulated, Proc, udp_channel
from .hardware import calrig_file, true_modulus

CELL = "L4"


@pytest.fixture
def rig(tmp_path):
    return calrig_file(tmp_path, "udp_multicast", udp_channel(), 50.0, HOST_SCALE)


def _calibrate(rig, out, *extra):
    return Proc("calibrate", CELL, "--rig", str(rig), "--out", str(out), *extra)


def _run_dirs(out):
    return [p for p in out.iterdir() if p.is_dir()] if out.exists() else []


def test_calibrates_the_emulated_cell_and_ends_in_hold(rig, tmp_path):
    with Emulated(rig, "--cell", CELL) as emu, _calibrate(rig, tmp_path / "rec") as proc:
        assert proc.proc.wait(180) == 0, proc.lines
        proc.stop()
        emu.wait_for("released: the link fell silent in hold", 10.0)
        assert emu.trips() == []
        emu.stop()
    calrig = load_calibration_rig(rig)
    record = load_calibration(rig.parent / "calibration" / f"{CELL}.yaml")
    e_true = true_modulus(CELL)
    # the procedure's own tolerance: E's error at the history's full scale within the
    # zero-return tolerance (5 N at 39,639 N: 1.3e-4 of E)
    full_scale = 39639.0
    err = abs(record.youngs_modulus / e_true - 1.0) * full_scale
    assert err < calrig.procedure.zero_return_tolerance, (record.youngs_modulus, e_true)
    assert len(record.history) == 1 and "rigdaq calibrate, run" in record.source
    (run,) = _run_dirs(tmp_path / "rec")
    for name in ("run.mcap", "calibration.npz", "report.md"):
        assert (run / name).is_file(), name
    meta = read_metadata(run / "run.mcap")
    assert meta["session"]["virtual"] == "false" and meta["session"]["cell"] == CELL
    assert meta["session"]["bus"] == f"udp_multicast {calrig.can.bus('cal').channel}"
    events = [e["kind"] for e in read_events(run / "run.mcap")]
    assert "abort" not in events and events.count("calibration_phase") == 3
    runs = {f.topic: f for f in McapRunReader(run / "run.mcap").frame_runs(("tx", "rx"))}
    assert set(runs) == {"/can/cal/tx", "/can/cal/rx"}
    assert any(f"{CELL} step 3/5 fit" in ln for ln in proc.lines)


def test_a_killed_emulator_fails_the_calibration_and_keeps_the_record(rig, tmp_path):
    record_path = rig.parent / "calibration" / f"{CELL}.yaml"
    before = record_path.read_bytes()
    with Emulated(rig, "--cell", CELL) as emu, _calibrate(rig, tmp_path / "rec") as proc:
        proc.wait_for("step 1/5 zero-return check", 120.0)
        emu.kill()
        assert proc.proc.wait(60) == 2, proc.lines
        proc.stop()
    assert any("no sample from the calibration rig" in ln for ln in proc.lines), proc.lines
    assert record_path.read_bytes() == before  # no record written as if good
    (run,) = _run_dirs(tmp_path / "rec")
    assert (run / "run.mcap").is_file() and not (run / "run.mcap.partial").exists()
    assert not (run / "calibration.npz").exists() and not (run / "report.md").exists()
    aborts = [e for e in read_events(run / "run.mcap") if e["kind"] == "abort"]
    assert len(aborts) == 1 and "no sample from the calibration rig" in aborts[0]["data"]["reason"]
    rx = [f for f in McapRunReader(run / "run.mcap").frame_runs(("rx",))]
    assert sum(len(f.frames) for f in rx) > 0  # what was recorded is kept


def test_a_stalled_rigdaq_trips_the_actuator_and_the_session_is_refused(rig, tmp_path):
    calrig = load_calibration_rig(rig)
    counter_timeout = 0.1 * HOST_SCALE
    calls = []

    def slow_recorder(bus, frames, direction):
        calls.append(direction)
        if len(calls) == 200:  # about 1 s into the phase: the recorder hangs
            time.sleep(2.5 * counter_timeout)

    with Emulated(rig, "--cell", CELL) as emu:
        load = Phase("load", "check", np.full(int(6 * calrig.can.sample_rate), -5000.0))
        with (
            BusBench(calrig, sink=slow_recorder) as bench,
            pytest.raises(CalibrationError, match="actuator tripped"),
        ):
            bench.drive(load)
        line = emu.wait_for("actuator tripped", 5.0)
        assert "counter watchdog" in line
        emu.wait_for("re-armed by a hold frame", 10.0)  # the session still ends in hold
        emu.wait_for("released: the link fell silent in hold", 10.0)
        emu.stop()


def test_emulate_refuses_a_calibration_rig_without_a_cell_or_a_leg_rig_fault(rig, capsys):
    from rigdaq.cli import main

    assert main(["emulate", str(rig), "--duration", "0.1"]) == 2
    assert "--cell" in capsys.readouterr().err
    assert main(["emulate", str(rig), "--cell", "L99", "--duration", "0.1"]) == 2
    assert "L99" in capsys.readouterr().err
    bad = ["--cell", CELL, "--fault", "amplifier-stop:amplifier=front", "--duration", "0.1"]
    assert main(["emulate", str(rig), *bad]) == 2
    assert "cell or reference" in capsys.readouterr().err
    leg = ["emulate", "rigs/multileaf-spring-only.yaml", "--cell", CELL, "--duration", "0.1"]
    with pytest.raises(ConfigError, match="no --cell with a leg rig"):
        from rigdaq.commands.emulate import _emulator

        _emulator(_args(leg), [], [])


def _args(argv):
    from rigdaq.cli import build_parser

    return build_parser().parse_args(argv)


def test_udp_multicast_buses_hear_only_their_own_group():
    from rigdaq.bus.open import open_bus
    from rigdaq.config.can import BusConfig

    from .hardware import ROOT

    dbc = ROOT / "rigs" / "calibration.dbc"
    a, b = udp_channel(), udp_channel()
    buses = [
        open_bus(BusConfig("cal", "udp_multicast", ch, 1_000_000, False, dbc)) for ch in (a, a, b)
    ]
    try:
        sender, same, other = buses
        sender.send(can.Message(arbitration_id=0x51, is_extended_id=False, data=bytes(8)))
        assert same.recv(2.0) is not None
        assert other.recv(0.3) is None
    finally:
        for bus in buses:
            bus.shutdown()


def test_the_hardware_path_imports_no_simulator_code():
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import rigdaq.calibrate.cell, rigdaq.calibrate.busbench, rigdaq.commands.calibrate\n"
        "print(sorted(m for m in sys.modules if m.startswith('rigdaq.sim')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
