"""Devices are protocols (rigdaq.devices) and the simulator is chosen at the edge: the production
modules of the hardware path import no simulator code at module level."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rigdaq"
PRODUCTION = (
    "devices.py",
    "bus/sender.py",
    "sequence/drivers.py",
    "sequence/runner.py",
    "sequence/records.py",
    "sequence/limits.py",
    "commands/monitor.py",
    "commands/run.py",
)


def module_level_imports(path: Path) -> set[str]:
    """Imports outside functions (a lazy import in a handler is the edge choosing)."""
    out: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        nodes = node.body if isinstance(node, ast.If) else [node]  # TYPE_CHECKING too
        for n in nodes:
            if isinstance(n, ast.Import):
                out |= {a.name for a in n.names}
            elif isinstance(n, ast.ImportFrom) and n.module:
                out.add(n.module)
    return out


@pytest.mark.parametrize("module", PRODUCTION)
def test_production_module_imports_no_simulator(module):
    bad = {m for m in module_level_imports(SRC / module) if m.startswith("rigdaq.sim")}
    assert not bad, f"{module} imports {sorted(bad)}"
