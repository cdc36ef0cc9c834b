"""``rigdaq stiffness SPRING``: the Appendix B table for a spring file, and its refusals."""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import pytest
import yaml

from rigdaq import cli
from rigdaq.analysis.beam import simply_supported_stiffness
from rigdaq.commands import stiffness
from rigdaq.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
MULTILEAF = ROOT / "springs" / "multileaf.yaml"
E, W, H = 207e9, 0.076, 0.014


def _run(path: Path) -> int:
    parser = argparse.ArgumentParser()
    stiffness.register(parser.add_subparsers())
    args = parser.parse_args(["stiffness", str(path)])
    return int(args.func(args))


def _write(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load(MULTILEAF.read_text())
    for key, value in changes.items():
        data[key] = value
    path = tmp_path / "spring.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_multileaf_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(MULTILEAF) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == (
        "spring multi-leaf (multileaf.yaml): 8 blades (3 full length), 76 x 14 mm, E 207 GPa"
    )
    assert out[1] == "hangers: front a = 510 mm, rear b = 478 mm, L = 988 mm"
    rows = [line.split() for line in out[4:10]]
    assert [(r[0], r[2]) for r in rows] == [
        (c, regime) for c in ("ideal", "none", "intermediate") for regime in ("solid", "layered")
    ]
    assert [r[1] for r in rows] == ["220", "220", "0", "0", "100", "100"]
    assert out[-1].startswith("SAE Eq B.3 layered (SF 1.25) [kN/m]: ideal ")


def test_clamping_and_regime_ordering() -> None:
    spring = stiffness.load_spring(MULTILEAF)
    table = {(r.clamping, r.regime): r.combined for r in stiffness.stiffness_rows(spring)}
    for regime in ("solid", "layered"):
        assert table["ideal", regime] > table["intermediate", regime] > table["none", regime]
    for clamping in stiffness.CLAMPINGS:
        assert table[clamping, "solid"] > 10 * table[clamping, "layered"]
    # With no clamping the layered spring lands in the measured range of its layered lines.
    assert 1.0e6 < table["none", "layered"] < 1.7e6


def test_no_clamping_layered_by_hand() -> None:
    spring = stiffness.load_spring(MULTILEAF)
    row = next(
        r for r in stiffness.stiffness_rows(spring) if (r.clamping, r.regime) == ("none", "layered")
    )
    # Unit-load closed form over the front half: sections end where blades end.
    ends = [0.0, 0.175, 0.240, 0.305, 0.370, 0.435, 0.510]
    blades = [8, 7, 6, 5, 4, 3]
    total = 0.0
    for (start, end), n in zip(itertools.pairwise(ends), blades, strict=True):
        total += ((0.510 - start) ** 3 - (0.510 - end) ** 3) / (n * W * H**3 / 12)
    assert row.front == pytest.approx(3 * E / total, rel=1e-12)


def test_all_full_length_is_a_simply_supported_beam(tmp_path: Path) -> None:
    path = _write(tmp_path, blades=[{"count": 8, "front": "full", "rear": "full"}],
                  stiffening_factor=1.5)  # fmt: skip
    spring = stiffness.load_spring(path)
    rows = {(r.clamping, r.regime): r for r in stiffness.stiffness_rows(spring)}
    i_layered = 8 * W * H**3 / 12
    exact = simply_supported_stiffness(E, i_layered, 0.510, 0.478)
    assert rows["none", "layered"].combined == pytest.approx(exact, rel=1e-12)
    assert rows["none", "solid"].combined == pytest.approx(64 * exact, rel=1e-12)
    # SAE B.3 with SF 1.5 is the prismatic cantilever: the same beam.
    assert stiffness.sae_estimate(spring, "none") == pytest.approx(exact, rel=1e-12)


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"rigdaq": "spring/0"}, "rigdaq"),
        ({"colour": "red"}, "colour"),
        ({"blade": {"width": "-76 mm", "thickness": "14 mm"}}, "blade.width"),
        ({"blade": {"width": "76 kg", "thickness": "14 mm"}}, "blade.width"),
        ({"blades": []}, "blades"),
        ({"blades": [{"count": 0, "front": "full", "rear": "full"}]}, "blades[0].count"),
        ({"blades": [{"count": 2, "front": "half", "rear": "full"}]}, "blades[0].front"),
        ({"blades": [{"count": 2, "front": "400 mm", "rear": "full"}]}, "blades.front"),
        ({"blades": [{"count": 2, "front": "full", "rear": "full", "x": 1}]}, "blades[0].x"),
        ({"blades": [{"count": 3, "front": "full", "rear": "full"},
                     {"count": 1, "front": "90 mm", "rear": "full"}]}, "blades.front"),
        ({"clamp": {"length": "1200 mm", "intermediate": "100 mm"}}, "clamp.length"),
        ({"clamp": {"length": "220 mm", "intermediate": "300 mm"}}, "clamp.intermediate"),
        ({"stiffening_factor": 0}, "stiffening_factor"),
    ],
)  # fmt: skip
def test_bad_spring_files_are_refused(tmp_path: Path, changes: dict[str, object], key: str) -> None:
    path = _write(tmp_path, **changes)
    with pytest.raises(ConfigError) as info:
        stiffness.load_spring(path)
    assert info.value.key == key
    assert info.value.file == str(path)


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="missing file"):
        stiffness.load_spring(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("rigdaq: [unclosed\n")
    with pytest.raises(ConfigError, match="valid YAML"):
        stiffness.load_spring(bad)


@pytest.mark.skipif("stiffness" not in cli.COMMANDS, reason="not yet registered in rigdaq.cli")
def test_cli_prints_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["stiffness", str(MULTILEAF)]) == 0
    assert cli.main(["stiffness", str(_write(tmp_path, rigdaq="x"))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "spring.yaml: rigdaq" in err
