"""Sequence files and plans: numbering, continuity, refusal before motion."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.errors import ConfigError, SignalError
from rigdaq.sequence.plan import build_plan, check_plan

ROOT = Path(__file__).resolve().parents[2]
RATE = 100.0


def write(tmp_path, steps, name="s"):
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump({"rigdaq": "sequence/1", "name": name, "steps": steps}))
    return p


def test_steps_are_continuous_and_numbered(tmp_path):
    seq = load_sequence(
        write(
            tmp_path,
            [
                {"tare": {"duration": "1 s"}},
                {"ramp": {"position": "-20 mm", "duration": "2 s"}},
                {"hold": {"position": "-30 mm", "duration": "1 s", "ramp": "1 s"}},
                {"ramp": {"position": "0 mm", "duration": "2 s"}},
                {"signal": {"name": "sine-0.5"}},
                {"dwell": {"duration": "0.5 s"}},
            ],
        )
    )
    plan = build_plan(seq, RATE)
    assert [s.index for s in plan] == list(range(len(plan)))
    assert [s.kind for s in plan] == [
        "tare",
        "ramp",
        "hold",
        "ramp",
        "zero-check",
        "signal",
        "zero-check",
        "dwell",
    ]
    x = np.concatenate([s.setpoints for s in plan])
    assert np.max(np.abs(np.diff(x))) < 2e-3  # no jumps between steps at 100 Hz
    assert plan[2].setpoints[-1] == pytest.approx(-0.03)
    assert plan[1].duration == pytest.approx(2.0)


def test_signal_must_start_where_the_rig_is(tmp_path):
    seq = load_sequence(
        write(
            tmp_path,
            [
                {"ramp": {"position": "-20 mm", "duration": "1 s"}},
                {"signal": {"name": "1"}},
            ],
        )
    )
    with pytest.raises(SignalError, match="add a ramp step"):
        build_plan(seq, RATE)


def test_plan_refused_before_motion_with_time_and_value(tmp_path):
    rig = load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")
    seq = load_sequence(
        write(
            tmp_path,
            [
                {"tare": {"duration": "1 s"}},
                {
                    "signal": {"name": "1", "scale": 2.0}
                },  # signal 1 extends 3 mm: x2 > the 2 mm stroke
            ],
        )
    )
    with pytest.raises(SignalError, match=r"stroke.*t = .* s.*step 2: signal 1"):
        check_plan(build_plan(seq, RATE), rig.limits)


@pytest.mark.parametrize(
    ("steps", "fragment"),
    [
        ([{"tare": {"duration": "1 N"}}], "steps[0].tare.duration"),
        ([{"jump": {}}], "one key naming the step"),
        ([{"signal": {"name": "1", "repeat": 0}}], "steps[0].signal.repeat"),
        ([{"dwell": {"duration": 1, "speed": 2}}], "steps[0].dwell.speed"),
        ([], "non-empty list"),
    ],
)
def test_sequence_refusals(tmp_path, steps, fragment):
    with pytest.raises(ConfigError) as e:
        load_sequence(write(tmp_path, steps))
    assert fragment in str(e.value) and "s.yaml" in str(e.value)


def test_shipped_sequences_fit_their_rig():
    rig = load_rig(ROOT / "rigs" / "multileaf-spring-only.yaml")
    for p in sorted((ROOT / "rigs" / "sequences").glob("*.yaml")):
        check_plan(build_plan(load_sequence(p), 50.0), rig.limits)
