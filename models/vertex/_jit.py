"""How the vertex kernels are compiled: serial and cached (default) or multithreaded.

Set the environment variable ``RHEOFRAME_VERTEX_PARALLEL=1`` before import to compile every
kernel with ``parallel=True`` (its ``prange`` loops then run on ``NUMBA_NUM_THREADS`` threads).
Parallel kernels are not cached: numba can crash when a cached function calls a parallel one
(numba issue #8578), and compiling all kernels one way avoids that mix.  Results do not depend
on the mode: no loop reduces across threads.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from numba import njit

__all__ = ["PARALLEL", "kernel"]

PARALLEL = os.environ.get("RHEOFRAME_VERTEX_PARALLEL", "0") == "1"


def kernel(function: Callable) -> Callable:
    """Compile ``function`` with numba in the configured mode."""
    return njit(cache=not PARALLEL, parallel=PARALLEL)(function)
