"""The package order is a contract: every import of every module of src/rigdaq, checked.

Every import counts: top level, inside a function (a lazy import hides no edge), under
``TYPE_CHECKING``, relative ones. A package may import itself and the packages below it in
:data:`ORDER` (low to high; packages on one level import none of each other), so the simulator
is imported only by sim/ and the command handlers above it; no modules import each other (a
loop within a package, e.g. through a lazy import, is refused too). The pure packages (``loadcell``,
``analysis``, ``signals``) import no CAN or file-format library and do no file I/O either.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rigdaq"

ORDER: tuple[tuple[str, ...], ...] = (
    ("errors", "_startup"),
    ("rigdaq", "fileio"),  # rigdaq: the package's own __init__ (errors, __version__)
    ("loadcell", "signals", "analysis"),
    ("canmodel",),
    ("config",),
    ("bus",),
    ("record",),
    ("devices",),
    ("sequence",),
    ("calibrate", "interchange"),
    ("catalog",),
    ("report",),
    ("characterise",),  # the programme uses report's plots and one-run reports
    ("campaign",),
    ("sim",),
    ("commands",),
    ("cli",),
    ("__main__",),
)
"""The package order, low to high (the house's, DESIGN.md and the issue-20 brief)."""

LEVEL = {pkg: i for i, level in enumerate(ORDER) for pkg in level}
PURE = ("loadcell", "analysis", "signals")
PURE_FORBIDDEN = ("can", "cantools", "h5py", "mcap")


def module_name(path: Path, root: Path = SRC) -> str:
    """``rigdaq.a.b`` of ``root/a/b.py`` (``rigdaq.a`` of ``root/a/__init__.py``)."""
    parts = ["rigdaq", *path.relative_to(root).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(tree: ast.AST, module: str, is_package: bool) -> set[str]:
    """Every module name ``tree`` imports, anywhere in it, relative ones resolved (``from X
    import y`` counts as X and as X.y, since y may be a module)."""
    here = module.split(".") if is_package else module.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = here[: len(here) - node.level + 1] if node.level else []
            target = ".".join([*base, *([node.module] if node.module else [])])
            out.add(target)
            out |= {f"{target}.{a.name}" for a in node.names if a.name != "*"}
    return out


def package(name: str) -> str | None:
    """The level name of a rigdaq module (``rigdaq.bus.open`` -> ``bus``; ``rigdaq`` itself
    and ``from rigdaq import __version__`` -> ``rigdaq``); None outside rigdaq."""
    parts = name.split(".")
    if parts[0] != "rigdaq":
        return None
    if len(parts) == 1 or parts[1] not in LEVEL:
        return "rigdaq"
    return parts[1]


def violations(root: Path = SRC) -> list[str]:
    """Every import of a module under ``root`` that breaks :data:`ORDER` or the pure rules."""
    out = []
    for path in sorted(root.rglob("*.py")):
        mod = module_name(path, root)
        text = path.read_text(encoding="utf-8")
        here = package(mod)
        assert here in LEVEL, f"{mod}: a package the order does not place ({here})"
        seen: set[str | None] = set()
        for name in sorted(imports(ast.parse(text), mod, path.name == "__init__.py")):
            there = package(name)
            if there in seen:  # one line per package imported: ``X`` before ``X.y``
                continue
            if there is None:
                top = name.split(".")[0]
                if here in PURE and top in PURE_FORBIDDEN:
                    out.append(f"{mod} imports {name} (a pure package)")
                continue
            if there != here and LEVEL[there] >= LEVEL[here]:
                out.append(f"{mod} imports {name} ({there} is not below {here})")
                seen.add(there)
        if here in PURE and "open(" in text.replace("np.open", ""):
            out.append(f"{mod} does file I/O (a pure package)")
    return out


def test_every_import_keeps_the_package_order() -> None:
    bad = violations()
    assert not bad, "the package order is broken:\n" + "\n".join(bad)


def module_cycles(root: Path = SRC) -> list[list[str]]:
    """Modules that import each other, through any chain of imports (lazy ones included): the
    package order allows imports within a package, not loops (a package's own ``__init__``
    does not count as a step)."""
    files = {module_name(p, root): p for p in root.rglob("*.py")}
    edges = {
        m: {
            t
            for t in imports(ast.parse(p.read_text(encoding="utf-8")), m, p.name == "__init__.py")
            if t in files and t != m and not m.startswith(t + ".")
        }
        for m, p in files.items()
    }
    reach: dict[str, set[str]] = {}
    for m in sorted(edges):
        seen, todo = set(), list(edges[m])
        while todo:
            t = todo.pop()
            if t not in seen:
                seen.add(t)
                todo.extend(edges[t])
        reach[m] = seen
    loops = {frozenset(n for n in reach[m] if m in reach[n]) | {m} for m in reach if m in reach[m]}
    return sorted(sorted(loop) for loop in loops)


def test_no_modules_import_each_other() -> None:
    assert module_cycles() == []


def test_a_planted_module_loop_is_found(tmp_path: Path) -> None:
    files = {
        "sim/a.py": "from rigdaq.sim import b\n",
        "sim/b.py": "def f():\n    from rigdaq.sim import c\n",  # lazy: still a step
        "sim/c.py": "import rigdaq.sim.a\n",
        "sim/d.py": "from rigdaq.sim import a\n",  # into the loop, not in it
    }
    loop = ["rigdaq.sim.a", "rigdaq.sim.b", "rigdaq.sim.c"]
    assert module_cycles(_tree(tmp_path, files)) == [loop]


def test_every_package_has_a_place_in_the_order() -> None:
    found = {p.name if p.is_dir() else p.stem for p in SRC.iterdir()}
    found -= {"__init__", "__pycache__", "py"}
    assert found <= set(LEVEL), sorted(found - set(LEVEL))


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "rigdaq"
    for rel, text in {"__init__.py": "", **files}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        (  # a lazy import in a function is an edge too
            {"config/__init__.py": "def f():\n    from rigdaq.sequence import plan\n"},
            "rigdaq.config imports rigdaq.sequence (sequence is not below config)",
        ),
        (  # so is one under TYPE_CHECKING
            {
                "bus/x.py": "from typing import TYPE_CHECKING\n"
                "if TYPE_CHECKING:\n    from rigdaq.record.run import RunDir\n"
            },
            "rigdaq.bus.x imports rigdaq.record.run (record is not below bus)",
        ),
        (  # a relative import, resolved
            {"sequence/__init__.py": "", "sequence/r.py": "from ..sim import rig\n"},
            "rigdaq.sequence.r imports rigdaq.sim (sim is not below sequence)",
        ),
        (  # the simulator outside sim/ and the command handlers
            {"report/x.py": "import rigdaq.sim.truth\n"},
            "rigdaq.report.x imports rigdaq.sim.truth (sim is not below report)",
        ),
        (  # packages on one level import none of each other
            {"calibrate/x.py": "from rigdaq.interchange import logs\n"},
            "rigdaq.calibrate.x imports rigdaq.interchange (interchange is not below calibrate)",
        ),
        (
            {"signals/x.py": "import can\n"},
            "rigdaq.signals.x imports can (a pure package)",
        ),
        (
            {"analysis/x.py": "def f(p):\n    return open(p).read()\n"},
            "rigdaq.analysis.x does file I/O (a pure package)",
        ),
    ],
)
def test_a_planted_bad_import_is_found(tmp_path: Path, files: dict[str, str], expected: str):
    assert expected in violations(_tree(tmp_path, files))


def test_imports_down_the_order_pass(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "commands/x.py": "def f():\n    from rigdaq.sim.rig import VirtualRig\n",
            "sim/x.py": "from rigdaq.calibrate.cell import BenchChoice\nfrom . import x\n",
            "config/x.py": "from rigdaq.canmodel import frames\nfrom rigdaq import __version__\n",
            "analysis/x.py": "import numpy as np\nfrom rigdaq.errors import GeometryError\n",
        },
    )
    assert violations(root) == []
