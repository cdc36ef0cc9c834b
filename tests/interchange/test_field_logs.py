"""``rigdaq import`` of real logs from other projects (``shared/data/field/logs``, see its
SOURCES.txt; skipped where absent: the files may not be committed) and of damaged copies of
them: cut at 1/4, 1/2 and 3/4, 64 bytes inverted at three places, renamed to each other's
suffixes. Each case imports right (exit 0), is refused in one line (exit 2) or imports what it
can and says ``DATA LOST`` (exit 3); none takes a traceback or hangs."""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest

from rigdaq.cli import main
from rigdaq.errors import RigdaqError
from rigdaq.interchange.logs import FORMATS, read_log

from ..field_data import FIELD_LOGS

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"


FIELD = FIELD_LOGS
LOGS = sorted(FIELD.iterdir()) if FIELD.is_dir() else []
#: Files of the folder that are no bus log rigdaq reads (their layout or content is another's).
NOT_BUS_LOGS = ("asammdf_test_", "savvycan_BusMasterLog", "savvycan_CarBusAnalyzer",
                "savvycan_GVRET")  # fmt: skip
#: Cuts nobody can see, complete files by their own account: an unfinalised MF4 (no header
#: counts its records) cut at a record boundary, a PEAK TRC (whose last line has no end of line)
#: cut just before the end of a line.
UNSEEN_CUTS = {("css_17BD1DB7_00000170.MF4", "cut1"), ("pycan_test_CanMessage_V1_1.trc", "cut3")}
SUFFIXES = sorted({s for s in FORMATS})
TALLY: Counter[str] = Counter()


def _cases() -> Iterator[tuple[str, str]]:
    for log in LOGS:
        yield log.name, "intact"
        for q in (1, 2, 3):
            yield log.name, f"cut{q}"
        for q in (1, 2, 3):
            yield log.name, f"flip{q}"
        for suffix in SUFFIXES:
            if suffix != log.suffix.lower():
                yield log.name, f"as{suffix}"


def _copy(log: Path, how: str, into: Path) -> Path:
    """``log`` as ``how`` damages it: cut at q/4, 64 bytes inverted from q/4, or renamed."""
    data = log.read_bytes()
    if how.startswith("as"):
        out = into / f"{log.stem}{how[2:]}"
    else:
        out = into / log.name
        q = int(how[-1]) * len(data) // 4 if how != "intact" else 0
        if how.startswith("cut"):
            data = data[:q]
        elif how.startswith("flip"):
            data = data[:q] + bytes(b ^ 0xFF for b in data[q : q + 64]) + data[q + 64 :]
    out.write_bytes(data)
    return out


@pytest.fixture(scope="module")
def intact() -> dict[str, tuple[int, list[str]]]:
    """Frames of each field log as rigdaq reads it (0 if refused) and its channels."""
    out: dict[str, tuple[int, list[str]]] = {}
    for log in LOGS:
        try:
            blocks = list(read_log(log))
        except (RigdaqError, ValueError):  # (ValueError: python-can's, before this rule)
            out[log.name] = (0, [])
            continue
        out[log.name] = (sum(len(b.frames) for b in blocks), sorted({b.channel for b in blocks}))
    return out


@pytest.fixture(scope="module", autouse=True)
def tally() -> Iterator[None]:
    """Print the cases' outcomes at the end of the module (shown with ``-s``)."""
    yield
    if TALLY:
        print(f"\nfield logs: {sum(TALLY.values())} cases: {dict(sorted(TALLY.items()))}")


@pytest.mark.timeout(30)
@pytest.mark.parametrize(("name", "how"), list(_cases()))
def test_a_field_log_imports_or_is_refused_in_one_line(
    name: str,
    how: str,
    intact: dict[str, tuple[int, list[str]]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    log = _copy(FIELD / name, how, tmp_path)
    frames, channels = intact[name]
    argv = ["import", str(log), "--rig", str(RIG), "--out", str(tmp_path / "runs")]
    argv += [a for c in channels for a in ("--bus", f"rig={c}")]
    try:
        rc = main(argv)
    except BaseException:
        TALLY["traceback"] += 1
        raise
    out, err = capsys.readouterr()
    TALLY[{0: "right", 2: "refused", 3: "data lost"}.get(rc, f"exit {rc}")] += 1
    assert rc in (0, 2, 3), (rc, out, err)
    assert "Traceback" not in err + out
    if rc == 2:
        assert err.count("\n") == 1 and err.startswith("rigdaq import: error:"), err
        assert log.name in err, err
    else:
        assert err == "", err
        got = sum(int(n) for n in re.findall(r" (?:rx|tx) (\d+)", out.splitlines()[0]))
        assert ("DATA LOST" in out) == (rc == 3), out
    if how == "intact":
        refused = name.startswith(NOT_BUS_LOGS)
        assert rc == (2 if refused else 0), (out, err)
        assert refused or got == frames
    elif how.startswith("cut") and frames and rc != 2:
        assert rc == 3 or (got == frames or (name, how) in UNSEEN_CUTS), out
    elif how.startswith("cut") and frames:  # refused: no frame before the cut could be read
        assert "got" in err and "expected" in err, err
