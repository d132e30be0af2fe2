"""``rheoframe sweep run|status|export``: run a sweep spec into a store, inspect it, export it.

Bad specs and stores raise ``ValueError``/``OSError``, which ``rheoframe`` reports in one line
(status 2), all before any work starts: ``run`` validates every task of the spec (material
and protocol) and the store, ``export`` its output paths; ``run`` exits with status 1 when
tasks failed (a failed vertex task's partial result is kept in the store, see
``rheoframe sweep status``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

__all__ = ["add_subparser"]


def add_subparser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sweep`` command (``run``, ``status``, ``export``) to an argparse subparsers set."""
    sweep = subparsers.add_parser("sweep", help="parameter sweeps on Dask (resumable store)")
    modes = sweep.add_subparsers(dest="mode", required=True)

    run = modes.add_parser("run", help="run every unfinished task of a spec into a store")
    run.add_argument("spec", help="sweep spec (TOML)")
    run.add_argument("--store", required=True, help="store directory")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="worker processes of a local cluster (default: the number of cores)")
    where.add_argument("--scheduler", default=None,
                       help="address of a running Dask scheduler, tcp://HOST:PORT")
    run.add_argument("--retry-failed", action="store_true", help="rerun failed tasks")
    run.add_argument("--checkpoint-interval", type=float, default=60.0,
                     help="wall seconds between checkpoints of vertex tasks (default 60)")
    run.add_argument("--quiet", action="store_true", help="no progress bars")
    run.set_defaults(func=_run)

    status = modes.add_parser("status", help="counts of done/failed/running tasks")
    status.add_argument("store", help="store directory")
    status.add_argument("--json", action="store_true", help="print JSON")
    status.set_defaults(func=_status)

    export = modes.add_parser("export", help="write the results as netCDF or CSV")
    export.add_argument("store", help="store directory")
    out = export.add_mutually_exclusive_group(required=True)
    out.add_argument("--netcdf", metavar="FILE", help="one netCDF file (to_xarray)")
    out.add_argument("--csv", metavar="DIR", help="one CSV per finished task, plus index.csv")
    export.set_defaults(func=_export)
    return sweep


def _run(args: argparse.Namespace) -> None:
    from rheoframe.sweep.spec import Sweep

    store = Sweep.from_file(args.spec).run(
        args.store, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
        retry_failed=args.retry_failed, checkpoint_interval=args.checkpoint_interval)
    status = store.status()
    print(_summary(status))
    if status["failed"]:
        print(f"rheoframe sweep run: {status['failed']} task(s) failed; see 'rheoframe sweep "
              f"status {args.store}', rerun with --retry-failed", file=sys.stderr)
        raise SystemExit(1)


def _summary(status: dict) -> str:
    return ", ".join(f"{k} {status[k]}" for k in ("total", "done", "failed", "running",
                                                   "pending"))


def _status(args: argparse.Namespace) -> None:
    from rheoframe.sweep.store import open_store

    status = open_store(args.store).status()
    if args.json:
        json.dump(status, sys.stdout, indent=1)
        print()
        return
    print(_summary(status) + f", partial {status['partial']}")
    store = open_store(args.store)
    for failure in status["failures"]:
        record = store.failure(failure["key"]) or {}
        kept = f" (outputs reached: {record['partial']})" if record.get("partial") else ""
        print(f"failed {failure['point']}: {failure['error']}{kept}")


def _label(point: dict) -> str:
    text = "_".join(f"{k}={v}" for k, v in point.items()) or "task"
    return re.sub(r"[^A-Za-z0-9_.=+-]", "-", text)


def _export_target(args: argparse.Namespace) -> Path:
    """The checked output of ``export`` (``OSError`` naming the flag and the problem)."""
    from rheoframe.validation import writable_directory

    if args.csv:
        return writable_directory(args.csv, f"--csv {args.csv}")
    path = Path(args.netcdf)
    if path.is_dir():
        raise IsADirectoryError(f"--netcdf {path} is a directory, not a file")
    writable_directory(path.parent, f"--netcdf {path}: its folder {path.parent}")
    return path


def _export(args: argparse.Namespace) -> None:
    from rheoframe.sweep.store import open_store

    store = open_store(args.store)
    target = _export_target(args)
    if args.netcdf:
        store.to_xarray().to_netcdf(target)
        print(target)
        return
    import pandas as pd

    out = target
    rows = []
    for point, result in store.results():
        name = f"{_label(point)}.csv"
        result.to_dataframe().to_csv(out / name, index=False)
        rows.append(dict(point, file=name))
    pd.DataFrame(rows, columns=[*store.sweep.axes, "file"]).to_csv(out / "index.csv",
                                                                    index=False)
    print(out)
