"""The commands that move the actuator: ``run --dry-run`` prints the plan and moves nothing,
``monitor --drive`` is refused on a real rig and checked against the limits, ``info`` shows the
exit status from the stop record."""

from pathlib import Path

import yaml

from rigdaq.cli import main

ROOT = Path(__file__).resolve().parents[2]
RIG = str(ROOT / "rigs" / "multileaf-spring-only.yaml")
DEMO = str(ROOT / "rigs" / "sequences" / "demo.yaml")


def seq(tmp_path, steps):
    p = tmp_path / "seq.yaml"
    p.write_text(yaml.safe_dump({"rigdaq": "sequence/1", "name": "cmd", "steps": steps}))
    return str(p)


def test_dry_run_prints_the_plan_and_its_extremes_and_moves_nothing(tmp_path, capsys):
    assert main(["run", DEMO, "--rig", RIG, "--dry-run", "--out", str(tmp_path / "rec")]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[1].split()[:3] == ["0", "tare", "tare"]
    assert "   2  signal     signal 1m-short" in out
    assert "8 steps, 103.0 s" in out
    assert "lowest position         -44.730 mm     limit    -80.000  ok" in out
    assert "peak |velocity|          58.976 mm/s   limit    500.000  ok" in out
    assert out.rstrip().endswith("nothing was moved")
    assert not (tmp_path / "rec").exists()  # no recording: nothing was opened


def test_dry_run_of_a_plan_beyond_the_stroke_shows_it_and_is_refused(tmp_path, capsys):
    s = seq(tmp_path, [{"ramp": {"position": "-90 mm", "duration": "2 s"}}])
    assert main(["run", s, "--rig", RIG, "--dry-run"]) == 2
    cap = capsys.readouterr()
    assert "lowest position         -90.000 mm     limit    -80.000  EXCEEDED" in cap.out
    assert "exceeds the stroke minimum limit" in cap.err and "step 0: ramp to -90 mm" in cap.err


def test_monitor_drive_is_refused_without_virtual(capsys):
    assert main(["monitor", RIG, "--drive", "sine", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "--drive: got 'sine', expected --virtual" in err and "rigdaq run" in err


def test_monitor_drive_beyond_the_stroke_is_refused_before_motion(capsys):
    argv = ["monitor", RIG, "--virtual", "--drive", "sine", "--amplitude", "41", "--duration", "1"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "'monitor --drive sine' exceeds the stroke minimum limit" in err


def test_info_shows_the_exit_status_of_the_stop_record(tmp_path, capsys):
    s = seq(tmp_path, [{"tare": {"duration": "0.5 s"}}, {"dwell": {"duration": "0.5 s"}}])
    assert main(["run", s, "--rig", RIG, "--virtual", "--out", str(tmp_path / "rec")]) == 0
    (run,) = [p for p in (tmp_path / "rec").iterdir() if p.is_dir()]
    capsys.readouterr()
    assert main(["info", str(run)]) == 0
    assert "\nexit status: success\n" in capsys.readouterr().out
