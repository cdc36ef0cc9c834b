"""The hardware path on real SocketCAN, as separate processes: ``rigdaq emulate`` on vcan0 in one
process and rigdaq (the real-time driver, or ``rigdaq run`` without ``--virtual``) in another.

The driver contract (normal run, runner stall, emulator killed, bus-off, Ctrl-C, kill -9 of
rigdaq) and the end-to-end path (emulate; run, with a `rigdaq monitor` live view beside it,
each in its own process; then info, process, fit and report of the recording, through the
CLI in the test's process).

The rig file is the spring-only rig at ``RATE`` = 10 Hz with its simulated actuator's watchdogs
``SCALE`` = 40 times the real ones (heartbeat 2 s, counter 4 s). Why: the VM of
scripts/vcan-run emulates its CPU 50-75 times slower than the host (docs/vcan.md), so a pause
of 1-2 ms in a host process is 50-150 ms there, beyond the real 50 ms heartbeat timeout, and
10 Hz (70 frames/s from the emulator) is what two Python processes hold in real time there.
What is checked is the behaviour (what trips, when, what is recorded), not timing; the 500 Hz
figures and the real timeouts belong to the host (tests/sequence/test_contract.py, bench/).
"""

import contextlib
import io
import re
import time

import pytest

from rigdaq.cli import main
from rigdaq.record.run import run_info
from rigdaq.sequence.runner import Runner

from ..contract import Emulated, Link, Proc, load, rig_file, sequence, signals_file

RATE, SCALE = 10.0, 40.0
STEPS = [
    {"tare": {"duration": "3 s"}},
    {"ramp": {"position": "-20 mm", "duration": "4 s"}},
    {"ramp": {"position": "0 mm", "duration": "4 s"}},
]
HANG = 600.0  # [s] bounds against a hang only (imports alone take a minute in the VM)
pytestmark = pytest.mark.timeout(1800)  # two Python processes start per test in the VM


def _link(tmp_path, *emulate):
    return Link("emulated", tmp_path, "socketcan", *emulate, rate=RATE, watchdog_scale=SCALE)


def _rig(tmp_path, channel):
    return rig_file(tmp_path, "socketcan", channel, RATE, SCALE)


def _run(link, tmp_path, progress=None):
    seq = load(sequence(tmp_path, STEPS))
    return Runner(link.rig, seq, link.open(), root=tmp_path / "rec", progress=progress).run()


def test_normal_run_on_vcan0_ends_in_hold_without_a_trip(vcan_channel, tmp_path):
    with _link(tmp_path) as link:
        r = _run(link, tmp_path)
        link.close_driver()
        assert r.status == "success", (r.reason, link.emulator.lines)
        link.emulator.wait_for("released: the link fell silent in hold", HANG)
        assert link.trips() == []
        assert run_info(r.run.path).exit_status == "success"


def test_a_stalled_runner_trips_the_actuator_on_vcan0(vcan_channel, tmp_path):
    done = []

    def stall(p):
        if p.step.index == 1 and p.step_time > 1.0 and not done:
            done.append(1)
            time.sleep(2.0 * SCALE * 0.1)  # twice the scaled counter timeout

    with _link(tmp_path) as link:
        r = _run(link, tmp_path, stall)
        assert done, f"the actuator tripped before the stall: {r.reason}"  # not by the stall
        assert r.status == "abort" and "actuator tripped" in r.reason, r.reason
        assert any("counter" in t for t in link.trips())


def test_a_killed_emulator_fails_the_run_with_its_data_kept(vcan_channel, tmp_path):
    with _link(tmp_path) as link:

        def kill(p):
            if p.step.index == 1 and p.step_time > 1.0 and link.emulator.proc.poll() is None:
                link.kill_rig()

        r = _run(link, tmp_path, kill)
        assert r.status == "fail" and "no sample from the rig" in r.reason, r.reason
        assert (r.run.path / "run.mcap").is_file() and (r.run.path / "run.h5").is_file()
        assert run_info(r.run.path).exit_status == "fail"


def test_bus_off_is_reported_and_the_run_stops_safely(vcan_channel, tmp_path):
    with _link(tmp_path, "--fault", "bus-off:at=5,for=0.5") as link:
        r = _run(link, tmp_path)
        link.close_driver()
        bus = r.link_health["buses"]["rig"]
        assert bus["bus_off_events"] >= 1
        assert "bus-off" in [b["limit"] for b in r.breaches]
        assert run_info(r.run.path).exit_status == r.status
        assert link.trips() == []


def _run_proc(rig, seq, out, *extra):
    # --force: the VM's 10 Hz sample clock is below the usual range (a warning, not a refusal)
    return Proc("run", str(seq), "--rig", str(rig), "--out", str(out), "--force", *extra)


def test_kill_9_of_rigdaq_trips_the_actuator_on_its_heartbeat(vcan_channel, tmp_path):
    rig = _rig(tmp_path, vcan_channel)
    with Emulated(rig) as emu, _run_proc(rig, sequence(tmp_path, STEPS), tmp_path / "rec") as proc:
        proc.wait_for("step 2/3", HANG)
        time.sleep(1.0)
        proc.kill()
        assert "heartbeat watchdog" in emu.wait_for("actuator tripped", HANG)


def test_sigint_of_rigdaq_ramps_down_and_holds(vcan_channel, tmp_path):
    rig = _rig(tmp_path, vcan_channel)
    with Emulated(rig) as emu, _run_proc(rig, sequence(tmp_path, STEPS), tmp_path / "rec") as proc:
        proc.wait_for("step 2/3", HANG)
        time.sleep(1.0)
        assert proc.interrupt(HANG) == 1, proc.lines
        emu.wait_for("released: the link fell silent in hold", HANG)
        assert emu.trips() == []
    (run_dir,) = [p for p in (tmp_path / "rec").iterdir() if p.is_dir()]  # beside: the catalog
    assert run_info(run_dir).exit_status == "abort"


def _command(*argv):
    """A rigdaq command in its own process; its exit status and output."""
    with Proc(*argv) as proc:
        rc = proc.proc.wait(HANG)
        proc.stop()
    return rc, "\n".join(proc.lines)


def _in_process(*argv):
    """A rigdaq command of the post-processing, in this process (its start alone takes a
    minute in the VM); its exit status and output, kept in memory (no capsys: its temporary
    file cannot be truncated on the VM's 9p /tmp once unlinked)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        rc = main(list(argv))
    return rc, out.getvalue()


def test_end_to_end_emulate_run_info_process_fit_report(vcan_channel, tmp_path):
    rig = _rig(tmp_path, vcan_channel)
    lib = signals_file(tmp_path)
    seq = sequence(tmp_path, [{"tare": {"duration": "3 s"}}, {"signal": {"name": "e2e-sine-slow"}}])
    monitor = ["monitor", str(rig), "--duration", "8", "--refresh", "1"]  # beside the run
    with Emulated(rig) as emu, Proc(*monitor) as view:
        rc, out = _command("run", str(seq), "--rig", str(rig), "--out", str(tmp_path / "rec"),
                           "--signals", str(lib), "--force")  # fmt: skip
        assert rc == 0, out
        assert view.proc.wait(HANG) == 0, view.lines
        view.stop()
        emu.wait_for("released: the link fell silent in hold", HANG)
        assert emu.trips() == []
    (seen,) = [
        m for ln in view.lines if (m := re.search(r"(\d+) samples .*samples lost (\d+)", ln))
    ]
    assert int(seen[1]) > 0 and seen[2] == "0", view.lines  # the live view saw the rig, whole
    (run_dir,) = [p for p in (tmp_path / "rec").iterdir() if p.is_dir()]  # beside: the catalog
    rc, out = _in_process("info", str(run_dir))
    assert rc == 0 and "exit status: success" in out, out
    assert "signal e2e-sine-slow (signal) done" in out
    for argv in (["process", str(run_dir)], ["fit", str(run_dir)], ["report", str(run_dir)]):
        rc, out = _in_process(*argv)
        assert rc == 0, out
    assert (run_dir / "analysis" / "report").is_dir()
