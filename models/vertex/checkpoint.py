"""Portable checkpoints of a running simulation (``.npz``: arrays plus a JSON header, no pickle).

A checkpoint holds the full configuration (positions, topology, box, strain), the time, the
outputs recorded so far and the run's description.  Files are written to a temporary name and
renamed, so an interrupted write never leaves a broken checkpoint.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .tiling import Tissue

__all__ = ["save_checkpoint", "load_checkpoint"]

_FORMAT = "rheoframe-vertex-checkpoint-1"
_TISSUE = (
    "positions",
    "cell_vertices",
    "cell_sides",
    "vertex_neighbors",
    "vertex_cells",
    "box",
    "cell_types",
)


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
    """
    path = Path(path)
    arrays = {f"tissue/{name}": getattr(tissue, name) for name in _TISSUE}
    arrays.update({f"record/{k}": np.asarray(v) for k, v in records.items()})
    arrays["scalars"] = np.array([tissue.strain, time])
    meta = dict(header, format=_FORMAT)
    arrays["header"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path) -> tuple[Tissue, float, dict[str, np.ndarray], dict]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Returns
    -------
    tissue, time, records, header
        As passed to :func:`save_checkpoint`.
    """
    with np.load(Path(path), allow_pickle=False) as data:
        header = json.loads(bytes(data["header"]).decode())
        if header.get("format") != _FORMAT:
            raise ValueError(f"{path}: not a rheoframe vertex checkpoint")
        strain, time = data["scalars"]
        tissue = Tissue(
            **{name: data[f"tissue/{name}"] for name in _TISSUE}, strain=float(strain)
        )
        records = {k[7:]: data[k] for k in data.files if k.startswith("record/")}
    return tissue, float(time), records, header
