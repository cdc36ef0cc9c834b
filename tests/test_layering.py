"""Layering is enforced: pure numerical packages import no I/O layer and do no file I/O."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rigdaq"
PURE = ("loadcell", "analysis", "signals")
FORBIDDEN = (
    "rigdaq.bus",
    "rigdaq.record",
    "rigdaq.sequence",
    "rigdaq.cli",
    "rigdaq.commands",
    "rigdaq.config",
    "rigdaq.sim",
    "rigdaq.report",
    "can",
    "cantools",
    "h5py",
    "mcap",
)


def imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


@pytest.mark.parametrize(
    "module",
    [p for pkg in PURE for p in sorted((SRC / pkg).rglob("*.py"))],
    ids=lambda p: str(p.relative_to(SRC)),
)
def test_pure_module_imports_no_io_layer(module):
    bad = {m for m in imports(module) for f in FORBIDDEN if m == f or m.startswith(f + ".")}
    assert not bad, f"{module.relative_to(SRC)} imports {sorted(bad)}"
    text = module.read_text()
    assert "open(" not in text.replace("np.open", ""), f"{module.name} does file I/O"
