"""The CLI starts without its heavy dependencies: ``python -m rigdaq``, lazy imports, and a
broken dependency that breaks only the commands that use it."""

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from rigdaq import __version__
from rigdaq.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
#: Packages no command may import before its handler runs.
HEAVY = (
    "numpy",
    "scipy",
    "numba",
    "matplotlib",
    "can",
    "cantools",
    "h5py",
    "mcap",
    "yaml",
    "asammdf",
    "pyarrow",
    "foxglove",
    "websockets",
)


def command_names() -> list[str]:
    """The subcommands as the parser names them (a module's name may differ: importlog)."""
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return list(sub.choices)


def python(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )


def blocked(packages: tuple[str, ...], argv: list[str]) -> subprocess.CompletedProcess[str]:
    """``rigdaq ARGV`` in a process where ``packages`` cannot be imported (as if broken)."""
    code = (
        "import sys\n"
        f"for name in {list(packages)!r}:\n"
        "    sys.modules[name] = None\n"
        "from rigdaq.cli import main\n"
        f"sys.exit(main({argv!r}))\n"
    )
    return python(code)


def test_python_dash_m_rigdaq_prints_the_version():
    proc = subprocess.run(
        [sys.executable, "-m", "rigdaq", "--version"], capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == f"rigdaq {__version__}"


def test_building_the_parser_imports_no_heavy_package():
    code = (
        "import sys\n"
        "from rigdaq.cli import build_parser\n"
        "build_parser()\n"
        f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    proc = python(code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""


@pytest.mark.parametrize("command", command_names())
def test_help_of_every_command_works_without_heavy_packages(command):
    proc = blocked(HEAVY, [command, "--help"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: rigdaq {command}")


def test_a_broken_dependency_breaks_only_its_command(tmp_path):
    ok = blocked(("matplotlib",), ["check", str(RIG)])
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.strip().endswith("ok")
    broken = blocked(("matplotlib",), ["signals", "plot", "1", "--out", str(tmp_path / "1.png")])
    assert broken.returncode == 2
    assert "Traceback" not in broken.stderr
    assert broken.stderr.count("\n") == 1
    assert broken.stderr.startswith(
        "rigdaq signals: error: this command needs the Python package 'matplotlib'"
    )
    assert not (tmp_path / "1.png").exists()


def test_debug_shows_the_import_error_traceback(tmp_path):
    out = str(tmp_path / "1.png")
    proc = blocked(("matplotlib",), ["--debug", "signals", "plot", "1", "--out", out])
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr and "ModuleNotFoundError" in proc.stderr


def test_model_names_match_the_fitting_code():
    from rigdaq.analysis.epls import MODELS
    from rigdaq.commands.fit import MODEL_NAMES

    assert tuple(MODELS) == MODEL_NAMES


def test_rigdaq_processes_skip_python_cans_mf4_logger() -> None:
    """A rigdaq command imports can without asammdf and pandas (python-can's MF4 logger, which
    rigdaq does not use: 0.5 s of every start; rigdaq._startup); asammdf still imports after,
    for rigdaq's own MDF4 export; and the setpoint sender child starts the same way."""
    code = (
        "import sys\n"
        "from rigdaq.cli import main\n"
        f"assert main(['check', {str(RIG)!r}]) == 0\n"
        "print(sorted(m for m in ('can', 'asammdf', 'pandas') if m in sys.modules))\n"
        "import asammdf, can.io.mf4\n"
        "print(can.io.mf4.asammdf, asammdf.MDF.__name__)\n"
    )
    r = python(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-2:] == ["['can']", "None MDF"], r.stdout
    from rigdaq.bus.sender import CHILD

    child = python(
        "import runpy, sys\n"
        "sys.argv = ['x', 'rigdaq.bus.rawcan']\n"  # any module importing can, run as the child
        "runpy.run_module('rigdaq._startup', run_name='__main__')\n"
        "print(sorted(m for m in ('can', 'asammdf', 'pandas') if m in sys.modules))\n"
    )
    assert CHILD[1:3] == ("-m", "rigdaq._startup") and child.returncode == 0, child.stderr
    assert child.stdout.splitlines()[-1] == "['can']", child.stdout
