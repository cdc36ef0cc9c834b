"""The Dask client of a campaign: a LocalCluster of worker processes, or a lab's scheduler."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from distributed import Client, LocalCluster

from rigdaq.errors import CampaignError

__all__ = ["campaign_client"]


@contextmanager
def campaign_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Client]:
    """A client on ``scheduler`` (``tcp://HOST:8786``), else on a LocalCluster of ``workers``
    single-threaded worker processes (default: one per core; the tasks hold the GIL).

    Raises
    ------
    CampaignError
        The scheduler cannot be reached within 20 s, or ``workers`` is below 1.
    """
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise CampaignError(f"--scheduler {scheduler}: cannot connect ({exc})") from exc
        with client:
            yield client
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise CampaignError(f"--workers: got {n}, expected at least 1")
    with (
        LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client
