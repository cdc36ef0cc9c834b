"""CLI code lives in ``rigdaq.commands`` only: no other module parses arguments, prints to the
terminal, asks the operator or exits the process (they return values, raise RigdaqError, or
take a progress callback that a command prints)."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "rigdaq"
#: The command layer, the entry points, and the simulator's own ``python -m`` node process.
ALLOWED = ("commands/", "cli.py", "__main__.py", "sim/canopen_node.py")
TERMINAL_CALLS = {"print", "input"}
TERMINAL_ATTRIBUTES = {("sys", "exit"), ("sys", "stdout"), ("sys", "stderr")}


def _calls(node: ast.AST, names: set[str]) -> bool:
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in names


def _names(node: ast.AST, pairs: set[tuple[str, str]]) -> bool:
    return (
        isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and (node.value.id, node.attr) in pairs
    )


def cli_code(path: Path) -> list[str]:
    """What in ``path`` belongs to a command: argparse imports, terminal calls, sys.exit."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import) and any(a.name == "argparse" for a in node.names):
            found.append(f"{node.lineno}: import argparse")
        elif isinstance(node, ast.ImportFrom) and node.module == "argparse":
            found.append(f"{node.lineno}: from argparse import")
        elif _calls(node, TERMINAL_CALLS):
            found.append(f"{node.lineno}: {node.func.id}()")  # type: ignore[attr-defined]
        elif _names(node, TERMINAL_ATTRIBUTES):
            found.append(f"{node.lineno}: {node.value.id}.{node.attr}")  # type: ignore[attr-defined]
    return sorted(found, key=lambda f: (int(f.split(":")[0]), f))


MODULES = [
    p for p in sorted(SRC.rglob("*.py")) if not p.relative_to(SRC).as_posix().startswith(ALLOWED)
]


@pytest.mark.parametrize("module", MODULES, ids=lambda p: p.relative_to(SRC).as_posix())
def test_no_cli_code_outside_commands(module: Path) -> None:
    found = cli_code(module)
    assert not found, f"{module.relative_to(SRC)} holds CLI code: {found}"


def test_the_check_finds_cli_code(tmp_path: Path) -> None:
    """The check itself: each kind of CLI code is found (so a pass above means something)."""
    sample = tmp_path / "sample.py"
    sample.write_text(
        "import argparse\nimport sys\n\ndef f():\n    print('x', file=sys.stderr)\n"
        "    input('go? ')\n    sys.exit(2)\n",
        encoding="utf-8",
    )
    assert cli_code(sample) == [
        "1: import argparse",
        "5: print()",
        "5: sys.stderr",
        "6: input()",
        "7: sys.exit",
    ]
