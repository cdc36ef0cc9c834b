"""rigdaq.canmodel is the layer under config: it imports nothing of rigdaq but errors and fileio,
at the top of a module or inside a function (every import statement of its source is read)."""

from __future__ import annotations

import ast
from pathlib import Path

import rigdaq.canmodel

ALLOWED = ("rigdaq.canmodel", "rigdaq.errors", "rigdaq.fileio")


def _rigdaq_imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import of a rigdaq module in ``path``, lazy ones included."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: within the package
                out.append((node.lineno, "rigdaq.canmodel"))
            elif node.module:
                out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return [(line, name) for line, name in out if name.split(".")[0] == "rigdaq"]


def test_canmodel_imports_only_errors_and_fileio() -> None:
    modules = sorted(Path(rigdaq.canmodel.__file__).parent.glob("*.py"))
    assert len(modules) >= 8  # frames, dbc, codec, encoder, eds, pdo, scaling and the package
    seen: set[str] = set()
    bad = []
    for path in modules:
        for line, name in _rigdaq_imports(path):
            seen.add(name)
            if not any(name == a or name.startswith(a + ".") for a in ALLOWED):
                bad.append(f"{path.name}:{line} imports {name}")
    assert not bad, bad
    # the check reads real imports: the package does import errors and its own modules
    assert any(n.startswith("rigdaq.errors.") for n in seen)
    assert any(n.startswith("rigdaq.canmodel.") for n in seen)


def test_the_check_sees_a_lazy_import(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from rigdaq.config.rig import load_rig\n    return load_rig\n")
    assert _rigdaq_imports(src) == [(2, "rigdaq.config.rig.load_rig")]
