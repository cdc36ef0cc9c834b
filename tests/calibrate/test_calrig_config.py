"""The calibration rig file (calrig/1): values, and refusals naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigdaq.config.calrig import load_calibration_rig
from rigdaq.errors import ConfigError

from .conftest import CALRIG


def test_values(calrig) -> None:
    p = calrig.procedure
    assert p.zero_return_tolerance == 5.0
    assert p.max_shakedown_cycles == 90
    assert p.modulus_range == (150e9, 250e9)
    assert calrig.reference_full_scale == 100e3
    assert calrig.force_limits == (-45e3, 25e3)
    assert calrig.can.sample_rate == 200.0
    assert calrig.calibration_dir.name == "calibration"
    assert {c.name for c in calrig.can.channels} >= {"cell", "reference"}


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = CALRIG.read_text()
    assert old in text
    p = tmp_path / "calibration.yaml"
    p.write_text(text.replace(old, new))
    for name in ("calibration.dbc",):
        (tmp_path / name).write_text((CALRIG.parent / name).read_text())
    (tmp_path / "sim").mkdir(exist_ok=True)
    (tmp_path / "sim" / "calibration.sim.yaml").write_text(
        (CALRIG.parent / "sim" / "calibration.sim.yaml").read_text()
    )
    return p


def test_reference_channel_missing(tmp_path) -> None:
    p = _variant(tmp_path, "    reference: {bus: cal, message: REF_CELL, signal: force}\n", "")
    with pytest.raises(ConfigError, match=r"can\.channels\.reference.*reference cell"):
        load_calibration_rig(p)


def test_wrong_schema_and_counts(tmp_path) -> None:
    with pytest.raises(ConfigError, match="schema"):
        load_calibration_rig(_variant(tmp_path, "rigdaq: calrig/1", "rigdaq: calrig/9"))
    with pytest.raises(ConfigError, match="check_cycles"):
        load_calibration_rig(_variant(tmp_path, "check_cycles: 3", "check_cycles: 0"))


def test_unknown_key(tmp_path) -> None:
    with pytest.raises(ConfigError):
        load_calibration_rig(_variant(tmp_path, "name: calibration", "name: calibration\nfoo: 1"))


def test_history_replaces_the_built_in_calibration_history(tmp_path) -> None:
    import yaml

    from rigdaq.calibrate.phases import calibration_phase

    from .hardware import HISTORY

    p = _variant(tmp_path, "  modulus_range:", "  history: short.yaml\n  modulus_range:")
    (tmp_path / "short.yaml").write_text(yaml.safe_dump(HISTORY))
    lib = load_calibration_rig(p).procedure.history
    phase = calibration_phase(50.0, library=lib)
    assert phase.command.min() == pytest.approx(-39639.0)
    assert phase.command.size < calibration_phase(50.0).command.size / 10
    other = dict(HISTORY, signals={"other": HISTORY["signals"]["calibration"]})
    (tmp_path / "short.yaml").write_text(yaml.safe_dump(other))
    with pytest.raises(ConfigError, match=r"short\.yaml: signals\.calibration"):
        load_calibration_rig(p)


def test_is_calibration_rig(tmp_path, calrig) -> None:
    from rigdaq.config.calrig import is_calibration_rig

    assert is_calibration_rig(CALRIG)
    assert not is_calibration_rig(CALRIG.parent / "multileaf-spring-only.yaml")
    assert not is_calibration_rig(tmp_path / "missing.yaml")
