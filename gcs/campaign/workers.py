"""Flying a campaign's runs on Dask: a ``distributed.LocalCluster`` sized to the machine, or
the workers of a scheduler already running (``tcp://host:8786``).

Every run is one task (gcs.campaign.task.fly_run) on a worker with one thread, so a worker
flies one mission at a time; Dask does the scheduling and the transport of rows back, and
reschedules the task of a worker that died (a second death records the run as failed). Rows
go to the journal as they come back, so an interrupted campaign loses only the runs in the
air.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from gcs.campaign.expand import RunPlan
from gcs.campaign.table import Journal, plan_row
from gcs.campaign.task import fly_run

__all__ = ["SchedulerError", "cluster_client", "default_workers", "fly_plans"]


class SchedulerError(Exception):
    """A scheduler that cannot be reached; str() is one line naming it."""


def default_workers() -> int:
    """One worker per core this process may use (a lockstep run keeps about one core busy:
    its station and simulator take turns)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def cluster_client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A distributed.Client: on ``scheduler`` if given, else on a LocalCluster of
    ``workers`` processes (default: default_workers()) with one thread each, its dashboard
    on any free port (never a fixed one another cluster on the machine may hold); the cluster
    is closed on leaving."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, ValueError) as exc:  # unreachable, or not an address
            raise SchedulerError(f"--scheduler {scheduler}: {exc}") from None
        with client:
            yield client
        return
    # Workers that are not daemonic processes may have children of their own: the fork
    # server their runs start from (gcs.run.warm); for the cluster's whole life, so
    # that a worker started again after a death is so too.
    with dask.config.set({"distributed.worker.daemon": False}):
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                               processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
        try:
            with Client(cluster) as client:
                yield client
        finally:
            cluster.close()


def job(plan: RunPlan, out: Path, duration: float | None, timeout_s: float, keep: str,
        collect: dict[str, str], fresh: bool = False) -> dict[str, Any]:
    """What a worker needs to fly one run (plain data; `gcs.campaign.task.fly_run`)."""
    return {"run_dir": str((out / "runs" / f"run{plan.index:05d}").resolve()),
            "mission": plan.mission, "duration": duration, "timeout_s": timeout_s,
            "keep": keep, "collect": collect, "fresh": fresh}


def refused_row(plan: RunPlan) -> dict[str, Any]:
    return plan_row(plan) | {"status": "refused", "reason": plan.refused, "exit_code": None}


def fly_plans(client: Any, plans: list[RunPlan], out: Path, journal: Journal,
              job_of: Callable[[RunPlan], dict[str, Any]],
              on_row: Callable[[dict[str, Any]], None]) -> None:
    """Submit every plan (refused ones are recorded at once, and ``client`` may be None when
    every plan is refused), journal each row as it comes back and hand it to ``on_row``. On
    KeyboardInterrupt the pending tasks are cancelled and the interrupt goes on."""
    from distributed import as_completed

    futures = {}
    for plan in plans:
        if plan.refused is not None:
            row = refused_row(plan)
            journal.append(row)
            on_row(row)
            continue
        future = client.submit(fly_run, job_of(plan), key=f"run-{plan.index:05d}-{plan.key}",
                               pure=False)
        futures[future] = plan
    try:
        for future in as_completed(list(futures)):
            plan = futures[future]
            if future.status == "finished":
                row = plan_row(plan) | future.result()
            else:
                exc = future.exception()
                row = plan_row(plan) | {"status": "error", "exit_code": None,
                                        "reason": f"task failed: {type(exc).__name__}: {exc}"}
            if row["status"] != "interrupted":  # the campaign's own stop: fly it next time
                journal.append(row)
            on_row(row)
    except KeyboardInterrupt:
        if futures:
            client.cancel(list(futures))
        raise
