"""Drive a sweep on Dask distributed: a local cluster by default, or a scheduler's cluster.

The driver submits every unfinished task (Dask key: a run token and the task's content hash)
and waits.  Workers
write results, errors, heartbeats and checkpoints straight into the store, so the driver holds
nothing that a kill could lose: rerunning the same command skips what finished and resumes
what was interrupted.  Dask reschedules the tasks of a worker that dies; a task that keeps
killing its workers is recorded as failed.
"""

from __future__ import annotations

import contextlib
import logging
import os
import uuid
from pathlib import Path

from rheoframe.sweep.spec import Sweep
from rheoframe.sweep.store import Store
from rheoframe.sweep.task import execute

__all__ = ["run_sweep", "local_cluster"]

#: Seconds between refreshes of the per-task progress bars.
POLL_SECONDS = 1.0


def local_cluster(workers: int):
    """A Dask ``LocalCluster`` of ``workers`` single-threaded worker processes, every server
    on 127.0.0.1 (HTTP endpoints on free ports, no dashboard), quiet logs.
    """
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None,
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                        silence_logs=logging.ERROR)


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None):
    from distributed import Client

    if scheduler is not None:
        with Client(scheduler, timeout=30) as client:
            yield client
        return
    n = os.cpu_count() or 1 if workers is None else workers
    with local_cluster(n) as cluster, Client(cluster) as client:
        yield client


def run_sweep(
    sweep: Sweep,
    store: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    retry_failed: bool = False,
    checkpoint_interval: float = 60.0,
    numba_threads: int | None = 1,
) -> Store:
    """Run every unfinished task of ``sweep`` into ``store``; returns the store.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    store : str or Path
        Store directory: created, or checked to hold this sweep (or one it extends;
        otherwise ``ValueError``).  On a cluster it must be on a disk every worker sees.
    workers : int, optional
        Worker processes of the local cluster (default: the number of cores).
    scheduler : str, optional
        Address of a running scheduler, ``"tcp://host:port"`` (instead of ``workers``).
    progress : bool
        tqdm bars: one over tasks, one per running simulation task.
    retry_failed : bool
        Rerun tasks recorded as failed (by default they stay failed).
    checkpoint_interval : float
        Wall seconds between checkpoints of simulation tasks (> 0).
    numba_threads : int or None
        numba threads per worker process (default 1; None leaves numba's default).
    """
    if workers is not None and scheduler is not None:
        raise ValueError("give workers or scheduler, not both")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise ValueError(f"workers = {workers!r} must be an integer >= 1")
    if not checkpoint_interval > 0:
        raise ValueError(f"checkpoint_interval = {checkpoint_interval!r} must be > 0")
    from tqdm.auto import tqdm

    tasks = sweep.validate()
    opened = Store.prepare(store, sweep)
    todo = [t for t in tasks
            if not opened.is_done(t.key) and (retry_failed or not opened.is_failed(t.key))]
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), disable=not progress,
               desc="sweep", unit="task")
    with bar:
        if not todo:
            return opened
        from distributed import wait

        token = uuid.uuid4().hex[:8]          # this run's Dask keys: never another run's results
        with _client(workers, scheduler) as client:
            futures = {
                client.submit(execute, task, str(opened.root), key=f"sweep-{token}-{task.key}",
                              checkpoint_interval=checkpoint_interval,
                              numba_threads=numba_threads): task
                for task in todo
            }
            pending = set(futures)
            bars: dict[str, tqdm] = {}
            failed = 0
            while pending:
                try:
                    finished, pending = wait(pending, timeout=POLL_SECONDS,
                                             return_when="FIRST_COMPLETED")
                except TimeoutError:
                    finished = set()
                for future in finished:
                    task = futures[future]
                    try:
                        outcome = future.result()
                    except Exception as exc:             # e.g. KilledWorker, lost scheduler
                        opened.write_failure(task.key, task.point, exc)
                        outcome = {"status": "failed"}
                    if outcome["status"] == "failed":
                        failed += 1
                        bar.set_postfix(failed=failed, refresh=False)
                    bar.update(1)
                    if task.key in bars:
                        bars.pop(task.key).close()
                if progress:
                    _task_bars(opened, bars)
            for b in bars.values():
                b.close()
    return opened


def _task_bars(store: Store, bars: dict) -> None:
    """Per-task bars for running simulation tasks, from their heartbeats."""
    from tqdm.auto import tqdm

    for key, marker in store.running().items():
        if "outputs" not in marker:
            continue
        if key not in bars:
            label = " ".join(f"{k}={v}" for k, v in marker["point"].items())
            bars[key] = tqdm(total=marker["of"], desc=label or key[:8], unit="out",
                             leave=False, position=len(bars) + 1)
        b = bars[key]
        b.total = marker["of"]
        b.n = marker["outputs"]
        b.set_postfix(call=marker["call"], refresh=False)
        b.refresh()
