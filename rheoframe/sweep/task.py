"""Run one task on a worker: build the material and protocol by name, run, store the outcome.

Materials that declare ``capabilities.checkpoint`` (the vertex model) checkpoint into the
store: every ``respond`` call of a task gets its own checkpoint file (a flow curve makes one
call per rate, in a fixed order) and ``resume=True``, so a task restarted on any worker
continues from the last checkpoint, and a finished call is read back instead of rerun.
Resumed runs are bit-for-bit those of uninterrupted ones (the capability's guarantee).
"""

from __future__ import annotations

import itertools
import time

from rheoframe.material import Material
from rheoframe.sweep.spec import Task
from rheoframe.sweep.store import Store

__all__ = ["execute", "checkpointing"]

#: Seconds between progress heartbeats written to the running marker.
HEARTBEAT_SECONDS = 1.0


def _limit_threads(numba_threads: int | None) -> None:
    """At most ``numba_threads`` numba threads in this process (None: leave as is)."""
    if numba_threads is None:
        return
    import numba

    numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))


def checkpointing(material: Material, store: Store, task: Task, interval: float) -> Material:
    """``material``, its every ``respond`` call checkpointing into ``store``; returns it.

    The ``i``-th call of the task (counted from 0) gets the checkpoint options of
    :attr:`~rheoframe.material.Capabilities.checkpoint`: ``checkpoint`` =
    ``store.checkpoint_path(task.key, i)``, ``checkpoint_interval`` = ``interval``,
    ``resume=True`` and a ``callback`` that writes a progress heartbeat into the task's
    running marker; options the protocol gives itself win.  The wrapped ``respond`` is
    bound to this instance only: the material keeps its class, and its own methods that
    call ``respond`` (a steady state measured from a run) go through it too.

    Raises
    ------
    TypeError
        If ``material`` does not declare ``capabilities.checkpoint``.
    """
    if not material.capabilities.checkpoint:
        raise TypeError(f"{type(material).__name__} does not declare capabilities.checkpoint")
    respond = material.respond
    calls = itertools.count()
    last_beat = [0.0]

    def checkpointed(flow, times, **options):
        call = next(calls)
        n = len(times)

        def heartbeat(index: int, record: dict) -> None:
            now = time.monotonic()
            if now - last_beat[0] >= HEARTBEAT_SECONDS or index == n - 1:
                last_beat[0] = now
                store.mark_running(task.key, task.point, call=call, outputs=index + 1, of=n)

        defaults = {"checkpoint": store.checkpoint_path(task.key, call),
                    "checkpoint_interval": interval, "resume": True, "callback": heartbeat}
        for name, value in defaults.items():
            if options.get(name) is None:
                options[name] = value
        return respond(flow, times, **options)

    # On the instance, not a subclass: the protocol and the material's own methods (the
    # vertex model's steady_state runs respond) both call ``material.respond``, once per run.
    material.respond = checkpointed  # type: ignore[method-assign]
    return material


def execute(task: Task, root: str, *, checkpoint_interval: float = 60.0,
            numba_threads: int | None = 1) -> dict:
    """Run ``task`` and write its result (or its error) into the store at ``root``.

    Idempotent: a task whose result is stored returns at once.  A task that raises is
    recorded in ``failed/`` and reported, not raised, so the sweep goes on.

    Parameters
    ----------
    task : Task
        The task.
    root : str
        The store directory (shared by all workers).
    checkpoint_interval : float
        Wall seconds between checkpoints of materials that declare
        ``capabilities.checkpoint`` (> 0).
    numba_threads : int or None
        numba threads for this worker process (default 1: one task per core).

    Returns
    -------
    dict
        ``{"key", "status": "done" | "failed" | "cached", "error" (if failed), "wall_time"}``.
    """
    store = Store(root)
    if store.is_done(task.key):
        return {"key": task.key, "status": "cached", "wall_time": 0.0}
    _limit_threads(numba_threads)
    start = time.perf_counter()
    store.mark_running(task.key, task.point)
    try:
        material = task.build_material()
        if isinstance(material, Material) and material.capabilities.checkpoint:
            checkpointing(material, store, task, checkpoint_interval)
        result = task.build_protocol().run(material)
        store.write_result(task.key, result)
    except Exception as exc:
        store.write_failure(task.key, task.point, exc)
        return {"key": task.key, "status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "wall_time": time.perf_counter() - start}
    finally:
        store.clear_running(task.key)
    return {"key": task.key, "status": "done", "wall_time": time.perf_counter() - start}

