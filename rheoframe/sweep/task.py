"""Run one task on a worker: build the material and protocol by name, run, store the outcome.

Simulation materials (the vertex model and its subclasses) checkpoint into the store: every
``respond`` call of a task gets its own checkpoint file (a flow curve makes one call per
rate, in a fixed order) and ``resume=True``, so a task restarted on any worker continues
from the last checkpoint, and a finished call is read back instead of rerun.  Resumed runs
are bit-for-bit those of uninterrupted ones (the vertex engine's guarantee).
"""

from __future__ import annotations

import time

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


def _is_simulation(cls: type) -> bool:
    from rheoframe.models.vertex import VertexModel

    return issubclass(cls, VertexModel)


def checkpointing(cls: type, store: Store, task: Task, interval: float) -> type:
    """A subclass of ``cls`` whose ``respond`` checkpoints into ``store`` and resumes.

    The subclass keeps ``cls``'s name, so results name the material as before.
    """
    calls = {"n": 0}
    last = {"beat": 0.0}

    def respond(self, flow, times, **options):
        call = calls["n"]
        calls["n"] += 1
        n = len(times)

        def heartbeat(index: int, record: dict) -> None:
            now = time.monotonic()
            if now - last["beat"] >= HEARTBEAT_SECONDS or index == n - 1:
                last["beat"] = now
                store.mark_running(task.key, task.point, call=call, outputs=index + 1, of=n)

        defaults = {"checkpoint": store.checkpoint_path(task.key, call),
                    "checkpoint_interval": interval, "resume": True, "callback": heartbeat}
        for name, value in defaults.items():
            if options.get(name) is None:
                options[name] = value
        return cls.respond(self, flow, times, **options)

    return type(cls.__name__, (cls,), {"respond": respond, "__qualname__": cls.__qualname__,
                                       "__module__": cls.__module__})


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
        Wall seconds between checkpoints of simulation tasks (> 0).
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
        cls = task.material_class()
        if _is_simulation(cls):
            cls = checkpointing(cls, store, task, checkpoint_interval)
        material = cls(**task.parameters)
        result = task.build_protocol().run(material)
        store.write_result(task.key, result)
    except Exception as exc:
        store.write_failure(task.key, task.point, exc)
        return {"key": task.key, "status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "wall_time": time.perf_counter() - start}
    finally:
        store.clear_running(task.key)
    return {"key": task.key, "status": "done", "wall_time": time.perf_counter() - start}

