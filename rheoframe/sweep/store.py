"""The sweep store: a directory that holds a sweep's spec, its finished results and its
partial work, and that never mixes runs.

Layout::

    DIR/sweep.json              manifest: format, rheoframe version, spec, tasks in grid order
    DIR/results/<key>.npz       finished results (``Result.save``), one per task
    DIR/failed/<key>.json       error records of tasks that raised
    DIR/failed/<key>.partial.npz  the outputs a failed vertex run reached (its error's
                                ``partial`` response), where there were any
    DIR/running/<key>.json      markers of started tasks (host, pid, progress; a heartbeat)
    DIR/checkpoints/<key>*.npz  periodic checkpoints of running vertex tasks

``<key>`` is the content hash of (material, parameters, protocol, rheoframe version) (see
:attr:`~rheoframe.sweep.spec.Task.key`).  Every file is written to a temporary name, flushed to
disk and renamed, so a kill at any moment leaves either the old file or the new one.
"""

from __future__ import annotations

import json
import os
import socket
import time
import traceback
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from rheoframe.sweep.spec import Sweep, Task
from rheoframe.validation import writable_directory

__all__ = ["Store", "open_store", "STALE_SECONDS"]

_FORMAT = "rheoframe-sweep-1"
#: A running marker from another host counts as stale after this long without a heartbeat.
STALE_SECONDS = 600.0


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _write_json(path: Path, data: dict) -> None:
    _atomic_write(path, json.dumps(data, indent=1).encode())


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this host is running (a zombie, killed but not yet reaped
    by its parent or by init, is not).
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:                      # no procfs (macOS) or gone meanwhile
        return True
    return stat.rsplit(")", 1)[-1].split()[0] != "Z"


def open_store(root: str | Path) -> Store:
    """Open an existing sweep store (read its manifest).

    Raises
    ------
    FileNotFoundError
        If ``root`` holds no ``sweep.json``.
    NotADirectoryError
        If ``root`` is a file.
    """
    store = Store(root)
    store.manifest()
    return store


class Store:
    """A sweep store directory (see the module docstring for its layout).

    Parameters
    ----------
    root : str or Path
        The store directory.  It must be visible to every worker (a shared disk on a cluster).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"Store({str(self.root)!r})"

    @property
    def path(self) -> Path:
        """The store directory (same as :attr:`root`)."""
        return self.root

    # -- manifest --------------------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        """Path of the manifest, ``sweep.json``."""
        return self.root / "sweep.json"

    def manifest(self) -> dict:
        """The manifest (``format``, ``rheoframe``, ``spec``, ``tasks``, ``history``)."""
        if self.root.exists() and not self.root.is_dir():
            raise NotADirectoryError(f"{self.root} is a file, not a sweep store (a directory)")
        data = _read_json(self.manifest_path)
        if data is None:
            raise FileNotFoundError(f"{self.root} is not a sweep store (no sweep.json)")
        if data.get("format") != _FORMAT:
            raise ValueError(f"{self.manifest_path}: unknown format {data.get('format')!r}")
        return data

    @property
    def sweep(self) -> Sweep:
        """The sweep this store holds."""
        return Sweep.from_dict(self.manifest()["spec"])

    def tasks(self) -> list[Task]:
        """The sweep's tasks in grid order."""
        return self.sweep.tasks()

    @classmethod
    def prepare(cls, root: str | Path, sweep: Sweep) -> Store:
        """Create the store for ``sweep``, or check that an existing one holds it.

        An existing store accepts the same sweep, or one that extends it (same material,
        settings, protocol and axes; a superset of values on each axis); the manifest then
        describes the larger sweep and finished tasks are kept.

        Raises
        ------
        ValueError
            If the store holds a different sweep or was made by another rheoframe version, or
            ``root`` is a non-empty directory that is not a store.
        OSError
            If ``root`` is a file (``NotADirectoryError``) or cannot be created or written;
            the message names it.
        """
        store = cls(root)
        writable_directory(store.root, f"store {store.root}")
        tasks = sweep.tasks()
        version = tasks[0].version
        entries = [{"key": t.key, "point": t.point} for t in tasks]
        if store.manifest_path.exists():
            manifest = store.manifest()
            if manifest["rheoframe"] != version:
                raise ValueError(f"store {store.root} was made by rheoframe "
                                 f"{manifest['rheoframe']}, this is {version}; use a new store")
            old = Sweep.from_dict(manifest["spec"])
            if old == sweep:
                return store
            why = old.difference(sweep)
            if why is not None:
                raise ValueError(f"store {store.root} holds a different sweep: {why}. "
                                 "Use a new store, or a spec that extends the stored grid.")
            history = manifest.get("history", []) + [manifest["spec"]]
        elif store.root.exists() and any(store.root.iterdir()):
            raise ValueError(f"store {store.root} is a non-empty directory without sweep.json; "
                             "give a new or empty directory")
        else:
            history = []
        for sub in ("results", "failed", "running", "checkpoints"):
            (store.root / sub).mkdir(parents=True, exist_ok=True)
        _write_json(store.manifest_path, {"format": _FORMAT, "rheoframe": version,
                                          "spec": sweep.to_dict(), "tasks": entries,
                                          "history": history})
        return store

    # -- files of one task -----------------------------------------------------------------
    def result_path(self, key: str) -> Path:
        """Path of a finished task's result."""
        return self.root / "results" / f"{key}.npz"

    def failure_path(self, key: str) -> Path:
        """Path of a failed task's error record."""
        return self.root / "failed" / f"{key}.json"

    def partial_path(self, key: str) -> Path:
        """Path of the partial result of a failed task (the outputs its run reached)."""
        return self.root / "failed" / f"{key}.partial.npz"

    def running_path(self, key: str) -> Path:
        """Path of a running task's marker."""
        return self.root / "running" / f"{key}.json"

    def checkpoint_path(self, key: str, call: int = 0) -> Path:
        """Checkpoint of the ``call``-th simulation run of a task (a flow curve makes several)."""
        return self.root / "checkpoints" / f"{key}.{call}.npz"

    def is_done(self, key: str) -> bool:
        """Whether the task's result is stored."""
        return self.result_path(key).exists()

    def is_failed(self, key: str) -> bool:
        """Whether the task failed and has no result."""
        return self.failure_path(key).exists() and not self.is_done(key)

    def write_result(self, key: str, result) -> Path:
        """Store a finished result atomically (then drop the task's checkpoints and error)."""
        path = self.result_path(key)
        tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
        result.save(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        for stale in (self.root / "checkpoints").glob(f"{key}.*"):
            stale.unlink(missing_ok=True)
        self.failure_path(key).unlink(missing_ok=True)
        self.partial_path(key).unlink(missing_ok=True)
        return path

    def load_result(self, key: str):
        """The stored result of task ``key`` (``rheoframe.load``)."""
        from rheoframe import load

        return load(self.result_path(key))

    def write_failure(self, key: str, point: dict, error: BaseException) -> None:
        """Record that task ``key`` raised ``error``.

        If the error carries a partial result (a vertex run's ``partial`` response: the
        outputs reached before it stopped), it is saved as :meth:`partial_path` and the
        record's ``"partial"`` names that file (relative to the store), else is None.
        """
        _write_json(self.failure_path(key), {
            "key": key,
            "point": point,
            "error": f"{type(error).__name__}: {error}",
            "traceback": "".join(traceback.format_exception(error)),
            "host": socket.gethostname(),
            "time": time.time(),
            "partial": self._write_partial(key, getattr(error, "partial", None)),
        })

    def _write_partial(self, key: str, partial) -> str | None:
        """Save a failed task's partial result (best effort: the error record matters more)."""
        path = self.partial_path(key)
        path.unlink(missing_ok=True)
        if partial is None or not hasattr(partial, "save"):
            return None
        tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
        try:
            partial.save(tmp)
            os.replace(tmp, path)
        except (OSError, TypeError, ValueError):
            tmp.unlink(missing_ok=True)
            return None
        return str(path.relative_to(self.root))

    def failure(self, key: str) -> dict | None:
        """The error record of task ``key``, or None."""
        return _read_json(self.failure_path(key))

    def mark_running(self, key: str, point: dict, **progress: Any) -> None:
        """Write (or refresh, as a heartbeat) the running marker of task ``key``."""
        _write_json(self.running_path(key), {
            "key": key, "point": point, "host": socket.gethostname(), "pid": os.getpid(),
            "heartbeat": time.time(), **progress,
        })

    def clear_running(self, key: str) -> None:
        """Remove the task's running marker, if any."""
        self.running_path(key).unlink(missing_ok=True)

    def running(self) -> dict[str, dict]:
        """Markers of tasks that are running now, by key (stale markers are skipped).

        A marker is live if its process is alive (same host) or, from another host, if its
        heartbeat is younger than :data:`STALE_SECONDS`.
        """
        live = {}
        host = socket.gethostname()
        for path in (self.root / "running").glob("*.json"):
            marker = _read_json(path)
            if marker is None or self.is_done(marker["key"]):
                continue
            if marker["host"] == host:
                ok = _alive(int(marker["pid"]))
            else:
                ok = time.time() - float(marker["heartbeat"]) < STALE_SECONDS
            if ok:
                live[marker["key"]] = marker
        return live

    # -- reading ---------------------------------------------------------------------------
    def status(self) -> dict:
        """Counts of the sweep's tasks and the recorded failures.

        Returns
        -------
        dict
            ``total``, ``done``, ``failed``, ``running``, ``pending`` (not started, or
            interrupted), ``partial`` (tasks with a checkpoint to resume from) and
            ``failures``: a list of ``{"point", "error", "key"}`` in grid order.
        """
        entries = self.manifest()["tasks"]
        running = self.running()
        done = failed = n_running = partial = 0
        failures = []
        for entry in entries:
            key = entry["key"]
            if self.is_done(key):
                done += 1
                continue
            record = self.failure(key)
            if record is not None:
                failed += 1
                failures.append({"point": entry["point"], "error": record["error"], "key": key})
            elif key in running:
                n_running += 1
            if any((self.root / "checkpoints").glob(f"{key}.*.npz")):
                partial += 1
        total = len(entries)
        return {"total": total, "done": done, "failed": failed, "running": n_running,
                "pending": total - done - failed - n_running, "partial": partial,
                "failures": failures}

    def results(self) -> Iterator[tuple[dict, Any]]:
        """``(point, result)`` for every finished task, in grid order.

        ``point`` is the task's grid values by axis name (e.g. ``{"p0": 3.8, "seed": 1}``);
        ``result`` is the protocol's result as ``rheoframe.load`` returns it.
        """
        for entry in self.manifest()["tasks"]:
            if self.is_done(entry["key"]):
                yield dict(entry["point"]), self.load_result(entry["key"])

    def to_dataframe(self):
        """One long table: the grid values, then every result column, one row per output.

        Unfinished tasks have no rows.
        """
        import pandas as pd

        frames = []
        for point, result in self.results():
            frame = result.to_dataframe()
            for i, (axis, value) in enumerate(point.items()):
                frame.insert(i, axis, value)
            frames.append(frame)
        if not frames:
            return pd.DataFrame(columns=list(self.sweep.axes))
        return pd.concat(frames, ignore_index=True)

    def to_xarray(self):
        """The finished results as an :class:`xarray.Dataset`.

        Dimensions are the grid axes (coordinates: their values), then one result axis:
        the first of the results' axes (``strain`` then ``time`` for transient responses,
        ``rate`` for flow curves, ...) on which all results agree (to 1e-9 relative; the
        coordinate holds the values of a longest result).  Every other result column
        (``shear_stress``, ``stress_xy``, ``perimeter``, ``orientation_xy``, ``time``, ...) is
        a float64 variable over all dimensions, NaN where a task has not finished or a result
        is shorter; ``done`` (bool, grid dims) says which tasks finished.  If every result has
        a single output (one-point flow curves on a ``protocol.rates`` axis), there is no
        result axis and every column is a variable over the grid.  ``attrs`` carry the spec
        (JSON), the model, the protocol (JSON) and the rheoframe version.

        Raises
        ------
        ValueError
            If the results share no axis (e.g. startup runs at different rates and strains).
        """
        import xarray as xr

        manifest = self.manifest()
        sweep = Sweep.from_dict(manifest["spec"])
        shape = sweep.shape
        done = np.zeros(shape, dtype=bool)
        found: dict[tuple, dict[str, np.ndarray]] = {}
        candidates: list[str] = []
        for task in sweep.tasks():
            if not self.is_done(task.key):
                continue
            result = self.load_result(task.key)
            if not candidates:
                candidates = list(dict.fromkeys([*getattr(result, "_axes", ()), result.axis]))
            found[task.index] = result.columns()
            done[task.index] = True
        coords: dict[str, Any] = {axis: list(values) for axis, values in sweep.grid.items()}
        dims = list(sweep.axes)
        data: dict[str, Any] = {"done": (dims, done)}
        if found:
            lengths = {len(next(iter(cols.values()))) for cols in found.values()}
            squeeze = lengths == {1}
            n = max(lengths)
            names = list(dict.fromkeys(k for cols in found.values() for k in cols))
            axis_name = None if squeeze else _shared_axis(found, candidates, n)
            if axis_name is not None:
                coords[axis_name] = next(c[axis_name] for c in found.values()
                                         if len(c[axis_name]) == n)
                names.remove(axis_name)
            for name in names:
                array = np.full(shape + (() if squeeze else (n,)), np.nan)
                for index, cols in found.items():
                    if name in cols:
                        values = np.asarray(cols[name], dtype=float)
                        array[index] = values[0] if squeeze else np.pad(
                            values, (0, n - values.size), constant_values=np.nan)
                data[name] = (dims if squeeze else dims + [axis_name], array)
        attrs = {"spec": json.dumps(manifest["spec"]), "rheoframe": manifest["rheoframe"],
                 "model": sweep.material, "protocol": json.dumps(sweep.protocol)}
        return xr.Dataset(data, coords=coords, attrs=attrs)


def _shared_axis(found: dict[tuple, dict[str, np.ndarray]], candidates: list[str],
                 n: int) -> str:
    """The first candidate axis on which every result agrees with a longest one."""
    for name in candidates:
        if not all(name in cols for cols in found.values()):
            continue
        longest = next(c[name] for c in found.values() if len(c[name]) == n)
        if all(np.allclose(c[name], longest[: len(c[name])], rtol=1e-9, atol=0.0)
               for c in found.values()):
            return name
    raise ValueError(f"the results share none of the axes {candidates} (same values in "
                     "every task); use to_dataframe() or results()")
