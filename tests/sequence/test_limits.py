"""Graded live limits with hysteresis."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.sequence.limits import Action, Limit, LimitMonitor


def test_breach_and_clear_with_hysteresis():
    lim = Limit("stroke", "x", -0.08, 0.002, Action.STOP, margin=0.001)
    mon = LimitMonitor((lim,))
    t = np.arange(6.0)
    assert mon.update(t, {"x": [0, -0.05, -0.081, -0.0795, -0.0785, -0.05]}) is Action.NONE
    # breached at t=2, still active at -0.0795 (inside the band but not by the margin),
    # cleared at -0.0785 (t=4)
    assert [b.time for b in mon.breaches] == [2.0]
    assert mon.breaches[0].value == pytest.approx(-0.081)


def test_state_carries_across_blocks():
    mon = LimitMonitor((Limit("f", "F", -10, 10, Action.HOLD, margin=1),))
    assert mon.update([0, 1], {"F": [0, 11]}) is Action.HOLD
    assert mon.update([2, 3], {"F": [9.5, 9.8]}) is Action.HOLD  # within the margin: no chatter
    assert mon.update([4], {"F": [8.9]}) is Action.NONE
    assert len(mon.breaches) == 1


def test_most_severe_action_wins_and_absolute():
    mon = LimitMonitor(
        (
            Limit("cell warn", "L1", 0, 0.9 * 49e3, Action.INDICATE, absolute=True),
            Limit("cell", "L1", 0, 49e3, Action.STOP, absolute=True),
        )
    )
    assert mon.update([0], {"L1": [-45e3]}) is Action.INDICATE
    assert mon.update([1], {"L1": [-50e3]}) is Action.STOP
    assert mon.reason() == "cell (stop); cell warn (indicate)"


def test_missing_channel_is_an_error():
    mon = LimitMonitor((Limit("f", "F", -1, 1, Action.STOP),))
    with pytest.raises(KeyError, match="'F'"):
        mon.update([0], {"x": [0]})


def test_nan_neither_breaches_nor_clears():
    mon = LimitMonitor((Limit("f", "F", -1, 1, Action.STOP),))
    assert mon.update([0, 1], {"F": [np.nan, 2]}) is Action.STOP
    assert mon.update([2], {"F": [np.nan]}) is Action.STOP


@given(st.lists(st.floats(-3, 3), min_size=1, max_size=200))
@settings(max_examples=100, deadline=None)
def test_blockwise_equals_whole(values):
    """Feeding a record whole or sample by sample gives the same breaches and final state."""
    lim = (Limit("f", "F", -1, 1, Action.HOLD, margin=0.2),)
    whole, parts = LimitMonitor(lim), LimitMonitor(lim)
    t = np.arange(len(values), dtype=float)
    whole.update(t, {"F": values})
    for i, v in enumerate(values):
        parts.update([float(i)], {"F": [v]})
    assert whole.breaches == parts.breaches and whole.action == parts.action
    # with a margin, no two breaches closer than a full swing back inside the band
    for a, b in zip(whole.breaches, whole.breaches[1:], strict=False):
        between = np.asarray(values[int(a.time) : int(b.time)])
        assert np.any(np.abs(between) <= 0.8)


def test_bad_limits_refused():
    with pytest.raises(ValueError, match="low"):
        Limit("x", "x", 1, -1, Action.STOP)
    with pytest.raises(ValueError, match="margin"):
        Limit("x", "x", -1, 1, Action.STOP, margin=1.5)


def test_absolute_limit_clears_near_zero():
    mon = LimitMonitor((Limit("cell", "L1", 0, 100, Action.STOP, margin=5, absolute=True),))
    assert mon.update([0, 1], {"L1": [-101, 0.0]}) is Action.NONE
    assert len(mon.breaches) == 1


def test_rig_limits_graded():
    from rigdaq.sequence.limits import rig_limits

    lims = rig_limits(("L1",), 49e3, (-70e3, 2e3), (-0.08, 0.002), 0.005)
    mon = LimitMonitor(lims)
    base = {
        "L1": [0.0],
        "actuator_force": [0.0],
        "displacement": [0.0],
        "tracking_error": [0.0],
        "interlock": [0.0],
        "tripped": [0.0],
        "loss_rate": [0.0],
        "bus_off": [0.0],
    }
    assert mon.update([0], base) is Action.NONE
    assert mon.update([0.5], {**base, "bus_off": [1.0]}) is Action.INDICATE
    assert mon.update([0.6], base) is Action.NONE
    assert mon.update([1], {**base, "L1": [-45e3]}) is Action.INDICATE
    assert mon.update([2], {**base, "tracking_error": [0.006]}) is Action.HOLD
    assert mon.update([3], {**base, "interlock": [1.0]}) is Action.STOP
    assert "interlock (stop)" in mon.reason()


def test_the_force_limit_is_actuator_force_and_the_old_key_is_refused(tmp_path):
    """``limits: actuator_force:`` bounds the actuator force (the ``actuator_force`` channel); a
    rig file still on the old key ``spring_force`` gets one line naming the new one."""
    import shutil
    from pathlib import Path

    from rigdaq.config import load_rig
    from rigdaq.errors import ConfigError
    from rigdaq.sequence.limits import limits_for

    root = Path(__file__).resolve().parents[2]
    rig = load_rig(root / "rigs" / "multileaf-spring-only.yaml")
    assert rig.limits.actuator_force == (-80e3, 2e3)
    (lim,) = [x for x in limits_for(rig) if x.name == "actuator force"]
    assert (lim.channel, lim.low, lim.high, lim.action) == (
        "actuator_force",
        -80e3,
        2e3,
        Action.STOP,
    )
    shutil.copytree(root / "rigs", tmp_path / "rigs")
    shutil.copytree(root / "calibration", tmp_path / "calibration")
    old = tmp_path / "rigs" / "multileaf-spring-only.yaml"
    old.write_text(old.read_text().replace("  actuator_force:", "  spring_force:"))
    with pytest.raises(ConfigError) as err:
        load_rig(old)
    msg = str(err.value)
    assert "limits.spring_force" in msg and "actuator_force" in msg and "\n" not in msg
