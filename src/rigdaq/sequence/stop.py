"""How a run stops: the exit status of what ended it, the ramp back, the safe-stop actions.

Every run ends with a stop record and an exit status: ``success``; ``abort`` (a limit, a hold
that did not clear, Ctrl-C, a recording fault, any other rigdaq error: the setpoint is ramped
back to the start position, then held); ``fail`` (the bus was lost: nothing can be commanded,
the actuator trips on the missing heartbeat, which is the safe state; or an unexpected
exception, raised again once the files are finished).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import BusError, RecordingError, RigdaqError
from rigdaq.signals import smooth_steps

__all__ = ["RAMP_DOWN_SPEED", "StopRun", "outcome", "ramp_back", "stop_safely"]

RAMP_DOWN_SPEED = 0.02
"""[m/s] mean speed of the ramp back to the start position after a stop."""


class StopRun(Exception):
    """A limit or a hold timeout asks for a safe stop (the step loop raises it)."""


def outcome(exc: BaseException) -> tuple[str, str]:
    """The exit status and reason of a run ended by ``exc``."""
    if isinstance(exc, StopRun):
        return "abort", str(exc)
    if isinstance(exc, KeyboardInterrupt):
        return "abort", "interrupted (Ctrl-C)"
    if isinstance(exc, RecordingError):
        return "abort", f"recording failed: {exc}"
    if isinstance(exc, BusError):
        return "fail", f"bus lost: {exc}"
    if isinstance(exc, RigdaqError):
        return "abort", f"{type(exc).__name__}: {exc}"
    return "fail", f"{type(exc).__name__}: {exc}"


def ramp_back(position: float, target: float, rate: float) -> NDArray[np.float64]:
    """The smooth ramp from ``position`` to ``target`` [m] at about ``RAMP_DOWN_SPEED`` (one
    second at least), one value per sample at ``rate`` [Hz]."""
    duration = max(1.0, abs(position - target) / RAMP_DOWN_SPEED)
    n = max(1, int(duration * rate))
    t = np.arange(1, n + 1) / rate
    out: NDArray[np.float64] = smooth_steps(t, [0.0, n / rate], [position, target])
    return out


def stop_safely(
    status: str, reason: str, actions: Sequence[tuple[str, Callable[[], None]]]
) -> tuple[str, str]:
    """Run the stop's ``actions`` (name, action) in order; the status and reason after.

    What failed is added to the reason; a lost bus on the way makes the status ``fail`` (the
    stop could not be commanded or seen) and ends the actions; a recording fault goes on to the
    next; a second Ctrl-C only cuts its action short.
    """
    notes = []
    for name, action in actions:
        try:
            action()
        except BusError as exc:
            notes.append(f"{name} failed: {exc}")
            status = "fail"
            break
        except RecordingError as exc:
            notes.append(f"{name} failed: {exc}")
        except KeyboardInterrupt:
            notes.append(f"{name} interrupted (Ctrl-C)")
    return status, "; ".join([reason, *notes]) if notes else reason
