"""What the commands write to the terminal besides their results: progress lines on stderr."""

from __future__ import annotations

import sys
from collections.abc import Callable


def stderr_progress(command: str) -> Callable[[str], None]:
    """A progress callback writing ``rigdaq COMMAND: message`` lines to stderr."""

    def show(message: str) -> None:
        print(f"rigdaq {command}: {message}", file=sys.stderr, flush=True)

    return show
