"""The size ratchet: no module of rigdaq over 450 lines, no function or method over 60.

Sizes are counted as the house's static layers check counts them: a module's lines (a last line
without an end of line counts), a function from its ``def`` line to its last line (decorators
not included, nested functions measured on their own too). ``ALLOWLIST`` names today's
offenders with their size: each may only shrink, and once it is under the limit (or gone) it
must leave the list, so the list only gets shorter.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "rigdaq"
MODULE_MAX, FUNCTION_MAX = 450, 60

#: Offenders allowed for now ("rigdaq/PATH" for a module, "rigdaq/PATH::QUALNAME" for a
#: function or method) -> their size in lines; each may only shrink. Issue 20 emptied it (it
#: began with 11 modules and 10 functions); keep it empty.
ALLOWLIST: dict[str, int] = {}


def module_lines(text: str) -> int:
    """Lines of a module's text, an unterminated last line included."""
    return text.count("\n") + (0 if text.endswith("\n") else 1)


def function_lines(tree: ast.AST) -> dict[str, int]:
    """Qualified name (``Class.method``, ``outer.inner``) -> lines from ``def`` to the last line;
    of two definitions under one name the longer counts."""
    out: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = prefix + child.name
                size = (child.end_lineno or child.lineno) - child.lineno + 1
                out[name] = max(size, out.get(name, 0))
                visit(child, name + ".")
            elif isinstance(child, ast.ClassDef):
                visit(child, prefix + child.name + ".")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


def oversize(package: Path) -> dict[str, int]:
    """Every module over MODULE_MAX and function over FUNCTION_MAX lines under ``package``,
    keyed ``PACKAGE/PATH`` and ``PACKAGE/PATH::QUALNAME``."""
    out: dict[str, int] = {}
    for path in sorted(package.rglob("*.py")):
        key = path.relative_to(package.parent).as_posix()
        text = path.read_text(encoding="utf-8")
        if module_lines(text) > MODULE_MAX:
            out[key] = module_lines(text)
        for name, size in function_lines(ast.parse(text)).items():
            if size > FUNCTION_MAX:
                out[f"{key}::{name}"] = size
    return out


def ratchet(found: dict[str, int], allowed: dict[str, int]) -> list[str]:
    """What breaks the ratchet, one line each (empty: it holds)."""
    problems = []
    for key, size in sorted(found.items()):
        limit = FUNCTION_MAX if "::" in key else MODULE_MAX
        if key not in allowed:
            problems.append(f"{key}: {size} lines, over {limit} (split it by meaning)")
        elif size > allowed[key]:
            problems.append(f"{key}: grew from {allowed[key]} to {size} lines (shrink it)")
    for key in sorted(allowed.keys() - found.keys()):
        problems.append(f"{key}: now within the limit or gone: remove it from the allowlist")
    return problems


def test_no_module_or_function_over_the_limits_beyond_the_allowlist() -> None:
    problems = ratchet(oversize(SRC), ALLOWLIST)
    assert not problems, "size ratchet:\n" + "\n".join(problems)


def test_allowlist_names_only_offenders() -> None:
    for key, size in ALLOWLIST.items():
        assert size > (FUNCTION_MAX if "::" in key else MODULE_MAX), key


def _plant(root: Path, module_size: int, function_size: int) -> Path:
    """A package ``pkg`` with ``big.py`` of ``module_size`` lines holding a method
    ``Box.run`` of ``function_size`` lines (decorated, with a nested helper of 3)."""
    pkg = root / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    body = ["class Box:", "    @staticmethod", "    def run() -> int:"]
    body += ["        def inner() -> int:", "            x = 1", "            return x"]
    body += ["        y = 0"] * (function_size - 5) + ["        return y"]
    body += ["", "", "z = 0"]
    body += ["z += 1"] * (module_size - len(body))
    (pkg / "sub" / "big.py").write_text("\n".join(body))  # no end of line on the last
    return pkg


def test_ratchet_counts_as_layers_does(tmp_path: Path) -> None:
    pkg = _plant(tmp_path, module_size=451, function_size=61)
    text = (pkg / "sub" / "big.py").read_text()
    assert module_lines(text) == 451
    assert function_lines(ast.parse(text)) == {"Box.run": 61, "Box.run.inner": 3}
    assert oversize(pkg) == {"pkg/sub/big.py": 451, "pkg/sub/big.py::Box.run": 61}
    assert oversize(_plant(tmp_path / "fits", module_size=450, function_size=60)) == {}


def test_ratchet_fails_on_a_new_offender(tmp_path: Path) -> None:
    found = oversize(_plant(tmp_path, module_size=451, function_size=61))
    problems = ratchet(found, {})
    assert problems == [
        "pkg/sub/big.py: 451 lines, over 450 (split it by meaning)",
        "pkg/sub/big.py::Box.run: 61 lines, over 60 (split it by meaning)",
    ]


def test_ratchet_lets_an_allowlisted_item_keep_or_lose_size_only(tmp_path: Path) -> None:
    found = oversize(_plant(tmp_path, module_size=470, function_size=70))
    assert ratchet(found, {"pkg/sub/big.py": 470, "pkg/sub/big.py::Box.run": 75}) == []
    grew = ratchet(found, {"pkg/sub/big.py": 469, "pkg/sub/big.py::Box.run": 70})
    assert grew == ["pkg/sub/big.py: grew from 469 to 470 lines (shrink it)"]


def test_ratchet_wants_an_item_under_the_limit_or_gone_off_the_list(tmp_path: Path) -> None:
    found = oversize(_plant(tmp_path, module_size=450, function_size=61))
    allowed = {"pkg/sub/big.py": 470, "pkg/sub/big.py::Box.run": 70, "pkg/gone.py::f": 80}
    assert ratchet(found, allowed) == [
        "pkg/gone.py::f: now within the limit or gone: remove it from the allowlist",
        "pkg/sub/big.py: now within the limit or gone: remove it from the allowlist",
    ]
