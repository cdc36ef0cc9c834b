"""The driver contract over the stepped driver, the real-time driver on the virtual bus and the
real-time driver against ``rigdaq emulate`` in another process (``udp_multicast``): a normal
run ends in hold without a trip; a stalled runner trips the actuator; a rig that falls silent
fails the run with its data kept; Ctrl-C ramps down and holds; kill -9 of rigdaq trips the
actuator on its heartbeat. tests/socketcan/test_contract_vcan.py runs the emulated case on
vcan0."""

import time

import pytest

from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.run import run_info
from rigdaq.sequence.runner import Runner

from ..contract import (
    EMULATED_RATE,
    HOST_SCALE,
    Emulated,
    Link,
    Proc,
    load,
    rig_file,
    sequence,
    udp_channel,
)

KINDS = ["stepped", "realtime", "emulated"]


@pytest.fixture(params=KINDS)
def link(request, tmp_path):
    lk = Link(request.param, tmp_path)
    yield lk
    lk.close()


def run(link, tmp_path, steps=None, progress=None):
    seq = load(sequence(tmp_path) if steps is None else sequence(tmp_path, steps))
    driver = link.open()
    return Runner(link.rig, seq, driver, root=tmp_path / "rec", progress=progress).run()


def tripped_bits(result):
    """The ACTUATOR_FB tripped bit of every recorded sample (from the HDF5 run file)."""
    import h5py

    with h5py.File(result.run.hdf5) as f:
        return f["tripped"][:] if "tripped" in f else None


def test_normal_run_ends_in_hold_without_a_trip(link, tmp_path):
    r = run(link, tmp_path)
    link.close_driver()
    assert r.status == "success", (r.reason, link.trips())
    assert link.trips() == []
    assert run_info(r.run.path).exit_status == "success"
    topics = {f.topic for f in McapRunReader(r.run.mcap).frame_runs(("tx",))}
    assert topics == {"/can/rig/tx"}
    if link.emulator is not None:
        link.emulator.wait_for("released: the link fell silent in hold", 5.0)


def test_ctrl_c_ramps_down_and_holds(link, tmp_path):
    def interrupt(p):
        if p.step.index == 1 and p.step_time > 1.0:
            raise KeyboardInterrupt

    r = run(link, tmp_path, progress=interrupt)
    assert r.status == "abort" and r.reason == "interrupted (Ctrl-C)"
    assert link.trips() == []
    info = run_info(r.run.path)
    assert info.exit_status == "abort"
    assert [s["status"] for s in info.steps] == ["done", "aborted"]
    assert r.samples > 0


@pytest.mark.parametrize("link", ["realtime", "emulated"], indirect=True)
def test_a_stalled_runner_trips_the_actuator_on_its_counter(link, tmp_path):
    stalled = []

    def stall(p):
        if p.step.index == 1 and p.step_time > 0.5 and not stalled:
            stalled.append(time.monotonic())
            time.sleep(0.1 * HOST_SCALE * 2.5)  # 2.5 counter timeouts

    r = run(link, tmp_path, progress=stall)
    assert r.status == "abort" and "actuator tripped" in r.reason
    assert any("counter" in t for t in link.trips())
    assert run_info(r.run.path).exit_status == "abort"


@pytest.mark.parametrize("link", ["realtime", "emulated"], indirect=True)
def test_a_silent_rig_fails_the_run_with_its_data_kept(link, tmp_path):
    def kill(p):
        if p.step.index == 1 and p.step_time > 0.5:
            link.kill_rig()

    r = run(link, tmp_path, progress=kill)
    assert r.status == "fail" and "no sample from the rig" in r.reason
    assert (r.run.path / "run.mcap").is_file() and (r.run.path / "run.h5").is_file()
    assert r.samples > 0.5 * link.rig.can.sample_rate
    assert run_info(r.run.path).exit_status == "fail"


def _run_until_moving(rig, tmp_path):
    """``rigdaq run`` in its own process, once it is in its ramp (step 2)."""
    proc = Proc("run", str(sequence(tmp_path)), "--rig", str(rig), "--out", str(tmp_path / "rec"))
    try:
        proc.wait_for("step 2/3", 60.0)
    except AssertionError:
        proc.kill()
        raise
    time.sleep(0.5)
    return proc


def test_kill_9_of_rigdaq_trips_the_actuator_on_its_heartbeat(tmp_path):
    rig = rig_file(tmp_path, "udp_multicast", udp_channel(), EMULATED_RATE, HOST_SCALE)
    emu = Emulated(rig)
    try:
        _run_until_moving(rig, tmp_path).kill()
        line = emu.wait_for("actuator tripped", 5.0)
        assert "heartbeat watchdog" in line
    finally:
        emu.stop()
    (run_dir,) = [p for p in (tmp_path / "rec").iterdir() if p.is_dir()]
    assert (run_dir / "run.mcap.partial").is_file()  # unfinished: rigdaq recover's job


def test_sigint_of_rigdaq_ramps_down_and_holds_without_a_trip(tmp_path):
    rig = rig_file(tmp_path, "udp_multicast", udp_channel(), EMULATED_RATE, HOST_SCALE)
    emu = Emulated(rig)
    try:
        proc = _run_until_moving(rig, tmp_path)
        assert proc.interrupt() == 1, proc.lines
        assert any("abort (interrupted (Ctrl-C))" in ln for ln in proc.lines), proc.lines
        emu.wait_for("released: the link fell silent in hold", 5.0)
        assert emu.trips() == []
    finally:
        emu.stop()
    (run_dir,) = [p for p in (tmp_path / "rec").iterdir() if p.is_dir()]
    info = run_info(run_dir)
    assert info.exit_status == "abort" and "Ctrl-C" in info.stop_reason


def test_end_to_end_emulate_run_info_process_fit_report(tmp_path, capsys):
    from rigdaq.cli import main

    from ..contract import signals_file

    rig = rig_file(tmp_path, "udp_multicast", udp_channel(), EMULATED_RATE, HOST_SCALE)
    seq = sequence(tmp_path, [{"tare": {"duration": "1 s"}}, {"signal": {"name": "e2e-sine"}}])
    emu = Emulated(rig)
    try:
        proc = Proc(
            "run",
            str(seq),
            "--rig",
            str(rig),
            "--out",
            str(tmp_path / "rec"),
            "--signals",
            str(signals_file(tmp_path)),
        )
        assert proc.proc.wait(120) == 0, proc.lines
        proc.stop()
        emu.wait_for("released: the link fell silent in hold", 5.0)
        assert emu.trips() == []
    finally:
        emu.stop()
    (run_dir,) = [p for p in (tmp_path / "rec").iterdir() if p.is_dir()]
    capsys.readouterr()
    assert main(["info", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "exit status: success" in out and "signal e2e-sine (signal) done" in out
    assert main(["process", str(run_dir)]) == 0
    assert main(["fit", str(run_dir)]) == 0
    assert "truth:" in capsys.readouterr().out
    assert main(["report", str(run_dir)]) == 0
    assert (run_dir / "analysis" / "report").is_dir()
