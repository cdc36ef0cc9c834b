"""The rigdaq command line: a thin layer over the Python API, one module per subcommand.

Each module in ``rigdaq.commands`` listed in ``COMMANDS`` defines ``register(subparsers)``, which
adds its parser and sets ``func`` to a callable taking the parsed namespace and returning an exit
code. A command module imports only light things (argparse, the standard library,
``rigdaq.errors``) at its top; numpy, scipy, numba, matplotlib, python-can and the rest are
imported inside its handlers, so ``rigdaq --help`` and ``--version`` start at once and a broken
optional dependency breaks only the commands that use it (one line, exit 2). A RigdaqError
prints as one line and exits 2; ``--debug`` shows the traceback instead. The libraries' log
lines (canopen, cantools, python-can, asammdf) and warnings (numpy's RuntimeWarning of empty
or NaN data among them) are shown only with ``--debug``: what rigdaq has to say it prints.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import signal
import sys
import warnings
from collections.abc import Iterator, Sequence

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


#: The loggers of the libraries rigdaq drives, silent unless ``--debug``.
LIBRARY_LOGGERS = ("canopen", "cantools", "can", "asammdf")


@contextlib.contextmanager
def quiet_libraries(debug: bool) -> Iterator[None]:
    """Within: the libraries' log lines and warnings reach stderr only with ``debug`` (then
    their INFO lines too). Their log records stop at a silent handler, and warnings are ignored
    but those rigdaq issues itself (module ``rigdaq``), save RuntimeWarning, which numpy
    attributes to rigdaq's line that called it; all is as before on leaving."""
    loggers = [logging.getLogger(name) for name in LIBRARY_LOGGERS]
    saved = [(log.handlers[:], log.propagate, log.level) for log in loggers]
    silent = logging.NullHandler()
    with warnings.catch_warnings():
        for log in loggers:
            if debug:
                log.setLevel(logging.INFO)
                shown = logging.StreamHandler()
                shown.setFormatter(logging.Formatter("%(name)s: %(levelname)s: %(message)s"))
                log.addHandler(shown)
                log.propagate = False
            else:
                log.addHandler(silent)
                log.propagate = False
        if not debug:
            warnings.simplefilter("ignore")
            warnings.filterwarnings("default", module=r"rigdaq(\.|$)")
            warnings.filterwarnings("ignore", category=RuntimeWarning)
        try:
            yield
        finally:
            for log, (handlers, propagate, level) in zip(loggers, saved, strict=True):
                log.handlers[:] = handlers
                log.propagate = propagate
                log.setLevel(level)


def main(argv: Sequence[str] | None = None) -> int:
    from rigdaq._startup import skip_can_mf4

    skip_can_mf4()  # python-can's MF4 logger (asammdf, pandas): 0.5 s of every start
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    with quiet_libraries(args.debug):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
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
    except BrokenPipeError:
        # The reader (``rigdaq info RUN | head``) closed the pipe: stop quietly, as git does.
        # stdout points at /dev/null so the interpreter's final flush cannot raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
