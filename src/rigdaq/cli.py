"""The rigdaq command line: a thin layer over the Python API, one module per subcommand.

Each module in ``rigdaq.commands`` listed in ``COMMANDS`` defines ``register(subparsers)``, which
adds its parser and sets ``func`` to a callable taking the parsed namespace and returning an exit
code. A RigdaqError prints as one line and exits 2; ``--debug`` shows the traceback instead.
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
    "check",
    "compare",
    "emulate",
    "fit",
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


def main(argv: Sequence[str] | None = None) -> int:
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
    except KeyboardInterrupt:
        print(f"rigdaq {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
