"""The signal library: rigs/signals.yaml, its validation, signals by name, package layering."""

from __future__ import annotations

import ast
import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from rigdaq.errors import ConfigError, SignalError
from rigdaq.signals import (
    DEFAULT_LIBRARY,
    default_library,
    displacement_signal,
    make_signal,
    parse_library,
)

ROOT = Path(__file__).resolve().parents[2]
LIBRARY_FILE = ROOT / "rigs" / "signals.yaml"
PACKAGE = ROOT / "src" / "rigdaq" / "signals"


def _library() -> dict[str, Any]:
    return copy.deepcopy(DEFAULT_LIBRARY)


def test_library_file_equals_the_built_in_default() -> None:
    assert yaml.safe_load(LIBRARY_FILE.read_text()) == DEFAULT_LIBRARY


def test_library_is_versioned_and_holds_every_signal_of_the_thesis() -> None:
    library = default_library()
    assert library.version == 1
    expected = {
        "1",
        "1m",
        "1m-short",
        "2",
        "3",
        "3-short",
        "4",
        "5",
        "sine-0.05",
        "sine-0.5",
        "sweep",
    }
    assert expected | {"shakedown", "calibration"} == set(library.signals)
    assert {library.get(n).quantity for n in expected} == {"displacement"}
    assert library.get("shakedown").quantity == "force"


@pytest.mark.parametrize("name", sorted(DEFAULT_LIBRARY["signals"]))
def test_every_library_signal_starts_and_ends_at_rest(
    name: str, assert_at_rest: Callable[..., None]
) -> None:
    t, y = make_signal(name, 200.0)
    assert t[0] == 0.0 and np.allclose(np.diff(t), 1 / 200.0)
    assert_at_rest(t, y)


@pytest.mark.parametrize("number", [1, 2, 3, 4, 5])
def test_displacement_signal_is_the_library_signal(number: int) -> None:
    t, x = displacement_signal(number, 20.0)
    t2, x2 = make_signal(str(number), 20.0, library=DEFAULT_LIBRARY)
    np.testing.assert_array_equal(t, t2)
    np.testing.assert_array_equal(x, x2)


@pytest.mark.parametrize("number", [0, 6, True, "1"])
def test_displacement_signal_numbers_are_1_to_5(number: Any) -> None:
    with pytest.raises(SignalError, match="1 to 5"):
        displacement_signal(number, 20.0)


def test_unknown_signal_names_list_the_known_ones() -> None:
    with pytest.raises(SignalError, match=r"no signal '6'.*1m"):
        make_signal("6", 20.0)


def test_seed_argument_overrides_the_library_seed() -> None:
    library = _library()
    library["signals"]["3"]["seed"] = 5
    np.testing.assert_array_equal(
        make_signal("3", 10.0, library=library)[1], make_signal("3", 10.0, seed=5)[1]
    )


def test_a_shorter_random_signal_from_an_edited_library_dict() -> None:
    library = _library()
    library["signals"]["3"]["duration"] = 60.0
    t, x = make_signal("3", 10.0, library=library)
    assert t[-1] == 60.0 and np.sqrt(np.mean(x**2)) == pytest.approx(0.0192)


@pytest.mark.parametrize(
    ("edit", "key", "expected"),
    [
        (lambda d: d.update(version=2), "version", "supported version"),
        (lambda d: d["signals"]["3"].update(rms=-1.0), "signals.3.rms", "> 0"),
        (lambda d: d["signals"]["3"].update(sign="up"), "signals.3.sign", "compression"),
        (lambda d: d["signals"]["3"].update(rsm=0.01), "signals.3.rsm", "one of the keys"),
        (lambda d: d["signals"]["1"].update(kind="square"), "signals.1.kind", "blocks"),
        (lambda d: d["signals"]["1"].update(blocks=[]), "signals.1.blocks", "non-empty"),
        (
            lambda d: d["signals"]["1"]["blocks"][2].pop("cycles"),
            "signals.1.blocks[2].cycles",
            "missing",
        ),
        (lambda d: d["signals"]["1"].update(transition=0.0), "signals.1", "transition"),
        (lambda d: d["signals"]["5"].update(offset_std=1.0), "signals.5.offset_std", "both"),
        (
            lambda d: d["signals"]["calibration"]["levels"].pop(),
            "signals.calibration",
            "ends at rest",
        ),
        (
            lambda d: d["signals"]["calibration"].update(levels=[[1.0]]),
            "signals.calibration.levels",
            "pairs",
        ),
        (lambda d: d["signals"].update({1: d["signals"]["1"]}), "signals.1", "quote"),
        (
            lambda d: d["signals"]["sweep"].update(method="cubic"),
            "signals.sweep.method",
            "logarithmic",
        ),
    ],
)
def test_library_errors_name_the_key_and_what_was_expected(
    edit: Any, key: str, expected: str
) -> None:
    library = _library()
    edit(library)
    with pytest.raises(ConfigError, match=expected) as info:
        parse_library(library, "rigs/signals.yaml")
    assert info.value.key == key
    assert str(info.value).startswith(f"rigs/signals.yaml: {key}:")


def test_signals_package_imports_no_io_layers() -> None:
    forbidden = (
        "rigdaq.bus",
        "rigdaq.record",
        "rigdaq.sequence",
        "rigdaq.cli",
        "rigdaq.config",
        "rigdaq.commands",
        "yaml",
        "h5py",
        "matplotlib",
    )
    for path in PACKAGE.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert not name.startswith(forbidden), f"{path.name} imports {name}"
