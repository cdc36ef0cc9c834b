"""Process start-up of rigdaq's own commands and child processes.

python-can's ``can.io.mf4`` imports asammdf, and with it pandas, at every ``import can``, for an
MF4 logger rigdaq does not use (rigdaq reads and writes MDF4 with asammdf itself:
:mod:`rigdaq.interchange`). That is 0.5 s of every command's start on a desktop and 25-40 s in
the emulated VM of scripts/vcan-run. :func:`skip_can_mf4` refuses that one import in a rigdaq
process (python-can then leaves its MF4 logger out, as it does where asammdf is not installed);
an import of asammdf from anywhere else is untouched. Library users' processes are left alone:
only rigdaq's entry points call it.
"""

from __future__ import annotations

import importlib.abc
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from types import FrameType, ModuleType

__all__ = ["skip_can_mf4"]

_MODULE = "can.io.mf4"


class _CanMf4Finder(importlib.abc.MetaPathFinder):
    """Refuses ``import asammdf`` from ``can.io.mf4`` only."""

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None = None,
        target: ModuleType | None = None,
    ) -> ModuleSpec | None:
        if fullname != "asammdf":
            return None
        frame: FrameType | None = sys._getframe(1)
        for _ in range(16):  # up through importlib's frames to the import statement
            if frame is None:
                break
            if frame.f_globals.get("__name__") == _MODULE:
                raise ModuleNotFoundError(f"asammdf is not imported for {_MODULE}", name=fullname)
            frame = frame.f_back
        return None


def skip_can_mf4() -> None:
    """Make ``import can`` skip python-can's MF4 logger in this process (idempotent; nothing
    where can is already imported)."""
    if "can" in sys.modules or any(isinstance(f, _CanMf4Finder) for f in sys.meta_path):
        return
    sys.meta_path.insert(0, _CanMf4Finder())


def run_module(argv: Sequence[str]) -> None:
    """``python -m rigdaq._startup MODULE [ARG...]``: run MODULE as ``__main__`` with ARGs,
    after :func:`skip_can_mf4` (rigdaq's child processes: the setpoint sender)."""
    import runpy

    skip_can_mf4()
    sys.argv = [argv[0], *argv[1:]]
    runpy.run_module(argv[0], run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    from rigdaq._startup import run_module as _run

    _run(sys.argv[1:])
