"""A mutator of the shipped configuration files through ``rigdaq check``.

Each example makes one mutation of one shipped file (the rig, a calibration, the sequence,
the DBC): a hostile value, a line deleted or doubled, a truncation, a flipped bit, an inserted
fragment (deep brackets, non-UTF-8 bytes, YAML tags and anchors), or a quantity rewritten as
the same value in plain SI. ``rigdaq check RIG --sequence SEQ`` must then answer 0 or 2 within
10 s, never a traceback; a hostile value of a quantity must be refused; an equivalent
rewrite must be accepted (nothing valid is lost). Budget: 150 examples, about 20 s here.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigdaq.cli import main
from rigdaq.config._reader import UNITS

from .conftest import no_hang

ROOT = Path(__file__).resolve().parents[2]
TARGETS = (
    "rigs/multileaf-spring-only.yaml",
    "calibration/L4.yaml",
    "rigs/sequences/demo.yaml",
    "rigs/rigdaq.dbc",
)
LINE = re.compile(r"^(\s*-?\s*[A-Za-z_][\w]*:[ \t]+)([^#{\[\s][^#]*?)([ \t]*#.*)?$")
QUANTITY = re.compile(r"^(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)(?: (\S+))?$")
NOT_QUANTITIES = {"name", "cell", "rigdaq", "date", "repeat", "seed"}
INVALID_QUANTITY = [
    ".nan", ".inf", "-.inf", "1e400", "9" * 400, "1e300 Pa", "12 parsec", "true", "[]", "{}",
    "''", "-1e-300 m^2 m",
]  # fmt: skip
FRAGMENTS = [
    "[" * 20000, "{" * 20000, "\n  a: &x [*x]\n", "!!python/object/apply:os.system ['true']",
    "\n\t", ": :", "\n- ", "\"\\xff\"", "\n<<: *nothing\n", "2012-02-30", "0x" + "f" * 300,
    "\n" + "k: v\n" * 3, "\u202e", "~",
]  # fmt: skip


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("lab")
    shutil.copytree(ROOT / "rigs", base / "rigs")
    shutil.copytree(ROOT / "calibration", base / "calibration")
    return base


def _lines(text: str, quantity: bool) -> list[int]:
    out = []
    for i, line in enumerate(text.splitlines()):
        m = LINE.match(line)
        if m and (not quantity or _is_quantity(m)):
            out.append(i)
    return out


def _is_quantity(m: re.Match[str]) -> bool:
    key = m.group(1).strip(" -:")
    q = QUANTITY.match(m.group(2).strip())
    return key not in NOT_QUANTITIES and q is not None and (q.group(2) in UNITS or not q.group(2))


def _replace(text: str, line_no: int, value: str) -> str:
    lines = text.splitlines()
    m = LINE.match(lines[line_no])
    assert m is not None
    lines[line_no] = m.group(1) + value + (m.group(3) or "")
    return "\n".join(lines) + "\n"


def _si(value: str) -> str:
    q = QUANTITY.match(value.strip())
    assert q is not None
    factor = UNITS[q.group(2)][1] if q.group(2) else 1.0
    return repr(float(q.group(1)) * factor)


@st.composite
def mutations(draw: st.DrawFn) -> tuple[str, str, bytes]:
    """(kind, target, mutated bytes) of one mutation of one shipped file."""
    target = draw(st.sampled_from(TARGETS))
    data = (ROOT / target).read_bytes()
    text = data.decode("utf-8", "replace")
    kinds = ["delete", "duplicate", "truncate", "flip", "insert"]
    if not target.endswith(".dbc") and _lines(text, True):
        kinds += ["hostile", "hostile", "equivalent"]
    kind = draw(st.sampled_from(kinds))
    lines = text.splitlines(keepends=True)
    if kind == "hostile":
        i = draw(st.sampled_from(_lines(text, True)))
        return kind, target, _replace(text, i, draw(st.sampled_from(INVALID_QUANTITY))).encode()
    if kind == "equivalent":
        i = draw(st.sampled_from(_lines(text, True)))
        m = LINE.match(text.splitlines()[i])
        assert m is not None
        return kind, target, _replace(text, i, _si(m.group(2))).encode()
    if kind in ("delete", "duplicate"):
        i = draw(st.integers(0, len(lines) - 1))
        lines[i : i + 1] = [] if kind == "delete" else [lines[i], lines[i]]
        return kind, target, "".join(lines).encode()
    pos = draw(st.integers(0, len(data) - 1))
    if kind == "truncate":
        return kind, target, data[:pos]
    if kind == "flip":
        bit = draw(st.integers(0, 7))
        return kind, target, data[:pos] + bytes([data[pos] ^ (1 << bit)]) + data[pos + 1 :]
    fragment = draw(st.sampled_from(FRAGMENTS)).encode() + draw(st.sampled_from([b"", b"\xff"]))
    return kind, target, data[:pos] + fragment + data[pos:]


@settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutation=mutations())
def test_mutated_config_is_refused_cleanly_or_accepted(
    lab: Path, capsys: pytest.CaptureFixture[str], mutation: tuple[str, str, bytes]
) -> None:
    kind, target, data = mutation
    path = lab / target
    path.write_bytes(data)
    try:
        with no_hang(10.0):
            status = main(
                [
                    "check",
                    str(lab / TARGETS[0]),
                    "--sequence",
                    str(lab / TARGETS[2]),
                    "--signals",
                    str(lab / "rigs" / "signals.yaml"),
                ]
            )
    finally:
        path.write_bytes((ROOT / target).read_bytes())
    err = capsys.readouterr().err
    assert status in (0, 2)
    if status == 2:
        assert len(err.strip().splitlines()) == 1 and len(err) < 1000, err
    if kind == "hostile":
        assert status == 2, f"accepted a hostile value in {target}"
    if kind == "equivalent":
        assert status == 0, f"refused an equivalent rewrite of {target}: {err}"
