"""Portable checkpoints of a running simulation (``.npz``: arrays plus a JSON header, no pickle).

A checkpoint holds the full configuration (positions, topology, box and its lattice, strain),
the time, the outputs recorded so far and the run's description.  Files are written to a
temporary name and renamed, so an interrupted write never leaves a broken checkpoint; a state
with NaN or inf is never written.  Every checkpoint is validated on load (shapes, dtypes,
index ranges, finiteness, topology, agreement with its header) and any defect raises
:class:`CheckpointError` naming the file.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from .box import EXTENSION, SHEAR, Lattice
from .tiling import MAX_SIDES, TISSUE_ARRAYS, Tissue, check_topology

__all__ = ["CheckpointError", "save_checkpoint", "load_checkpoint", "check_writable"]

_FORMAT = "rheoframe-vertex-checkpoint-1"


class CheckpointError(ValueError):
    """A checkpoint file is unreadable, damaged, or belongs to another run."""


def check_writable(path: str | Path) -> Path:
    """Make sure a checkpoint can be written at ``path`` (before a run starts).

    Creates and removes the temporary file the writer uses next to ``path``.

    Raises
    ------
    CheckpointError
        If ``path`` is a directory or its folder is missing or not writable.
    """
    path = Path(path)
    if path.is_dir():
        raise CheckpointError(f"checkpoint {path} is a directory")
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb"):
            pass
        tmp.unlink()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path} cannot be written: {exc.strerror}") from None
    return path


def save_checkpoint(
    path: str | Path,
    tissue: Tissue,
    time: float,
    records: dict[str, np.ndarray],
    header: dict,
) -> Path:
    """Write a checkpoint atomically; returns the path.

    Parameters
    ----------
    path : str or Path
        Target file (``.npz``).
    tissue : Tissue
        Configuration at ``time``.
    time : float
        Simulation time reached.
    records : dict of str to ndarray
        Outputs recorded so far, each with the output index as first axis.
    header : dict
        JSON-serialisable description of the run (parameters, flow, output times, counters).

    Raises
    ------
    FloatingPointError
        If the configuration holds NaN or inf (the previous checkpoint is kept).
    """
    path = Path(path)
    if not (np.all(np.isfinite(tissue.positions)) and np.isfinite(tissue.strain)):
        raise FloatingPointError(
            f"refusing to checkpoint a non-finite state at t = {time:.6g}; {path} is kept"
        )
    arrays = {f"tissue/{name}": getattr(tissue, name) for name in TISSUE_ARRAYS}
    arrays.update({f"record/{k}": np.asarray(v) for k, v in records.items()})
    arrays["scalars"] = np.array([tissue.strain, time])
    arrays["lattice"] = np.array(tissue.lattice, dtype=float)
    meta = dict(header, format=_FORMAT)
    arrays["header"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)
    return path


def _lattice(values: np.ndarray) -> Lattice:
    """The :class:`Lattice` saved as ``[kind, h00, h01, h10, h11, period, phase]`` (a
    checkpoint without one holds a Lees-Edwards box).
    """
    kind, *rest = (float(x) for x in values)
    if kind not in (SHEAR, EXTENSION) or len(rest) != 6:
        raise ValueError("lattice")
    return Lattice(int(kind), *rest)


def _require(ok: bool, path: Path, what: str) -> None:
    if not ok:
        raise CheckpointError(f"{path}: damaged checkpoint ({what})")


def _validate(path: Path, tissue: Tissue, time: float, records: dict, header: dict) -> None:
    n_c, n_v = tissue.cell_sides.shape[0], tissue.positions.shape[0]
    ints = ("cell_vertices", "cell_sides", "vertex_neighbors", "vertex_cells", "cell_types")
    for name in ints:
        _require(getattr(tissue, name).dtype == np.int64, path, f"{name} is not int64")
    shapes = {
        "positions": (n_v, 2),
        "cell_vertices": (n_c, MAX_SIDES),
        "cell_sides": (n_c,),
        "vertex_neighbors": (n_v, 3),
        "vertex_cells": (n_v, 3),
        "box": (2,),
        "cell_types": (n_c,),
    }
    for name, shape in shapes.items():
        got = getattr(tissue, name).shape
        _require(got == shape, path, f"{name} has shape {got}, expected {shape}")
    _require(n_c >= 1 and n_v == 2 * n_c, path, f"{n_v} vertices for {n_c} cells")
    _require(tissue.positions.dtype == np.float64, path, "positions are not float64")
    _require(bool(np.all(np.isfinite(tissue.positions))), path, "non-finite positions")
    _require(bool(np.all(np.isfinite(tissue.box)) and np.all(tissue.box > 0)), path, "box")
    _require(bool(np.isfinite(tissue.strain) and np.isfinite(time) and time >= 0), path, "time")
    h = np.array(tissue.lattice[1:5]).reshape(2, 2)
    _require(bool(np.all(np.isfinite(h)) and np.linalg.det(h) > 0), path, "lattice")
    sides = tissue.cell_sides
    _require(bool(np.all((sides >= 3) & (sides <= MAX_SIDES))), path, "cell side counts")
    used = np.arange(MAX_SIDES)[None, :] < sides[:, None]
    cv = tissue.cell_vertices
    _require(bool(np.all((cv[used] >= 0) & (cv[used] < n_v)) and np.all(cv[~used] == -1)),
             path, "cell vertex indices out of range")  # fmt: skip
    vn, vc = tissue.vertex_neighbors, tissue.vertex_cells
    _require(bool(np.all((vn >= 0) & (vn < n_v)) and np.all((vc >= 0) & (vc < n_c))),
             path, "vertex table indices out of range")  # fmt: skip
    try:
        check_topology(tissue)
    except ValueError as exc:
        raise CheckpointError(f"{path}: damaged checkpoint (topology: {exc})") from None
    params = header.get("parameters", {})
    _require(params.get("n_cells", n_c) == n_c, path, "cell count differs from its header")
    counters = header.get("counters")
    times = header.get("times")
    _require(isinstance(counters, list) and len(counters) == 3, path, "header counters")
    _require(isinstance(times, list), path, "header output times")
    n_rows = counters[2]
    _require(isinstance(n_rows, int) and 0 <= n_rows <= len(times), path, "row count")
    for name, value in records.items():
        _require(value.shape[:1] == (n_rows,), path, f"record {name} has the wrong length")
        if value.dtype.kind == "f":
            _require(bool(np.all(np.isfinite(value))), path, f"non-finite record {name}")


def load_checkpoint(path: str | Path) -> tuple[Tissue, float, dict[str, np.ndarray], dict]:
    """Read and validate a checkpoint written by :func:`save_checkpoint`.

    Returns
    -------
    tissue, time, records, header
        As passed to :func:`save_checkpoint` (the header with its ``counters``).

    Raises
    ------
    CheckpointError
        If the file is missing, unreadable, not a vertex checkpoint or fails validation.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(bytes(data["header"]).decode())
            if not isinstance(header, dict) or header.get("format") != _FORMAT:
                raise CheckpointError(f"{path}: not a rheoframe vertex checkpoint")
            strain, time = (float(x) for x in data["scalars"])
            arrays = {name: np.array(data[f"tissue/{name}"]) for name in TISSUE_ARRAYS}
            lattice = _lattice(data["lattice"]) if "lattice" in data.files else None
            records = {k[7:]: np.array(data[k]) for k in data.files if k.startswith("record/")}
    except CheckpointError:
        raise
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint {path} does not exist") from None
    except (OSError, EOFError, KeyError, ValueError, TypeError, zipfile.BadZipFile) as exc:
        reason = type(exc).__name__
        raise CheckpointError(f"{path}: unreadable or damaged checkpoint ({reason})") from None
    tissue = Tissue(**arrays, strain=strain, lattice=lattice)
    _validate(path, tissue, time, records, header)
    return tissue, time, records, header
