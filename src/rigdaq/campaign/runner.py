"""Run one task per run on a Dask client: progress per run, a failed run reported, the others
kept.

A worker that dies mid-task (killed, out of memory) is the scheduler's business: it reruns
the worker's tasks elsewhere (``distributed.scheduler.allowed-failures`` times) and the
campaign goes on. A task that raises is one failed run, reported with its error.
"""

from __future__ import annotations

import secrets
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from distributed import Client, Future, as_completed

from rigdaq.campaign.tasks import TaskResult

__all__ = ["Outcome", "Task", "run_tasks"]


@dataclass(frozen=True)
class Task:
    """One run's work: ``func(*args)`` on a worker."""

    run_id: str
    func: Callable[..., TaskResult]
    args: tuple[Any, ...]


@dataclass(frozen=True)
class Outcome:
    """How one run's task ended."""

    run_id: str
    ok: bool
    message: str


def run_tasks(
    client: Client,
    tasks: Sequence[Task],
    on_result: Callable[[TaskResult], str],
    progress: Callable[[str], None],
) -> list[Outcome]:
    """Submit every task, then report each as it ends (``[i/n] RUN: summary``).

    ``on_result`` gets each result on the client (where the catalog is written) and returns a
    note to append to the progress line (empty for none).
    """
    batch = secrets.token_hex(4)  # keys unique on a lab scheduler shared by campaigns
    futures: dict[Future, str] = {
        client.submit(t.func, *t.args, key=f"rigdaq-{t.func.__name__}-{t.run_id}-{batch}"): t.run_id
        for t in tasks
    }
    out = []
    for i, fut in enumerate(as_completed(futures), 1):
        run_id = futures[fut]
        if fut.status == "finished":
            res: TaskResult = fut.result()
            if res.error:
                outcome = Outcome(run_id, False, res.error)
            else:
                note = on_result(res)
                outcome = Outcome(run_id, True, res.summary + (f" ({note})" if note else ""))
        else:
            exc = fut.exception()
            outcome = Outcome(run_id, False, f"{type(exc).__name__}: {exc}")
        progress(
            f"[{i}/{len(tasks)}] {run_id}: " + ("" if outcome.ok else "FAILED: ") + outcome.message
        )
        out.append(outcome)
    return out
