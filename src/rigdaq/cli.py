"""The rigdaq command line: a thin layer over the Python API, one module per subcommand.

Each module in ``rigdaq.commands`` listed in ``COMMANDS`` defines ``register(subparsers)``, which
adds its parser and sets ``func`` to a callable taking the parsed namespace and returning an exit
code. A command module imports only light things (argparse, the standard library,
``rigdaq.errors``) at its top; numpy, scipy, numba, matplotlib, python-can and the rest are
imported inside its handlers, so ``rigdaq --help`` and ``--version`` start at once and a broken
optional dependency breaks only the commands that use it (one line, exit 2). A RigdaqError
prints as one line and exits 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from rigdaq import __version__
from rigdaq.errors import RigdaqError

COMMANDS = (
    "calibrate",
    "catalog",
    "characterise",
    "check",
    "compare",
    "emulate",
    "export",
    "fit",
    "importlog",
    "info",
    "ls",
    "monitor",
    "process",
    "recover",
    "report",
    "run",
    "signals",
    "stiffness",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rigdaq", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"rigdaq {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"rigdaq.commands.{name}").register(sub)
    return parser


def _missing(exc: ImportError) -> str:
    package = (exc.name or "?").split(".")[0]
    return (
        f"this command needs the Python package {package!r}, which cannot be imported ({exc}); "
        "reinstall rigdaq with its extras: pip install 'rigdaq[interchange]'"
    )


def main(argv: Sequence[str] | None = None) -> int:
    from rigdaq._startup import skip_can_mf4

    skip_can_mf4()  # python-can's MF4 logger (asammdf, pandas): 0.5 s of every start
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except RigdaqError as exc:
        if args.debug:
            raise
        print(f"rigdaq {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:
        if args.debug:
            raise
        print(f"rigdaq {args.command}: error: {_missing(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"rigdaq {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
