"""What a vertex model needs of the machine, estimated before anything is built.

The peak memory of a model is that of building its rest-state tiling (a periodic Voronoi
diagram of the seeds and their 8 images, scipy's ``Voronoi``): about 14 kB per cell,
measured as the peak resident-set growth of :func:`~.tiling.random_tiling` (14.6 kB at 4096
cells, 14.0 kB at 16384 and 65536).  The run itself needs less (tissue, rest-state copy,
force and ``rkc`` work arrays: under 2 kB per cell).  :data:`MEMORY_PER_CELL` rounds the
measured peak up.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["MEMORY_PER_CELL", "estimate_memory", "memory_limit", "check_memory"]

#: Estimated peak bytes per cell of a vertex model (building its tiling dominates).
MEMORY_PER_CELL = 15_000

_CGROUP_LIMITS = (Path("/sys/fs/cgroup/memory.max"),                      # cgroup v2
                  Path("/sys/fs/cgroup/memory/memory.limit_in_bytes"))    # cgroup v1


def estimate_memory(n_cells: int) -> int:
    """Estimated peak memory in bytes of a vertex model of ``n_cells`` cells."""
    return int(n_cells) * MEMORY_PER_CELL


def _physical_memory() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):      # no sysconf (Windows) or no such name
        return None


def _cgroup_limit() -> int | None:
    for path in _CGROUP_LIMITS:
        try:
            text = path.read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            return int(text)
    return None


def memory_limit() -> int | None:
    """The memory this process can have at most, in bytes: the machine's physical memory,
    or the container's (cgroup) limit if lower; None where neither is known.
    """
    known = [m for m in (_physical_memory(), _cgroup_limit()) if m]
    return min(known) if known else None


def check_memory(n_cells: int) -> None:
    """``ValueError`` naming ``n_cells``, the estimate and the limit if a model of
    ``n_cells`` cells cannot fit in :func:`memory_limit`.
    """
    limit = memory_limit()
    need = estimate_memory(n_cells)
    if limit is not None and need > limit:
        raise ValueError(
            f"n_cells = {n_cells} needs an estimated {need / 1e9:.3g} GB of memory (about "
            f"{MEMORY_PER_CELL / 1e3:g} kB per cell, to build its tiling), more than the "
            f"{limit / 1e9:.3g} GB this machine has: n_cells must be <= "
            f"{limit // MEMORY_PER_CELL} here"
        )
