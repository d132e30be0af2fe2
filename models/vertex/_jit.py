"""How the vertex kernels are compiled: serial and cached (default) or multithreaded.

Set the environment variable ``RHEOFRAME_VERTEX_PARALLEL=1`` before import to compile every
kernel with ``parallel=True`` (its ``prange`` loops then run on ``NUMBA_NUM_THREADS`` threads).
Parallel kernels are not cached: numba can crash when a cached function calls a parallel one
(numba issue #8578), and compiling all kernels one way avoids that mix.  Results do not depend
on the mode: no loop reduces across threads.

numba checks a cached kernel only against its own source file, so a kernel whose callee in
another file changed (an edit, a ``git checkout`` that rewrites only that file) would load
its stale machine code and run the old callee.  So on import the cached kernels are deleted
whenever the sources of this package differ from those they were compiled from
(:func:`clear_stale`; the digest is kept beside them).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path

from numba import njit

__all__ = ["PARALLEL", "STAMP", "kernel", "clear_stale", "sources_digest"]

PARALLEL = os.environ.get("RHEOFRAME_VERTEX_PARALLEL", "0") == "1"

#: File in the kernel cache directory holding the digest of the sources it was compiled from.
STAMP = "rheoframe_vertex_sources.sha256"


def kernel(function: Callable) -> Callable:
    """Compile ``function`` with numba in the configured mode."""
    return njit(cache=not PARALLEL, parallel=PARALLEL)(function)


def sources_digest(directory: Path) -> str:
    """SHA-256 over the names and contents of the ``*.py`` files in ``directory``."""
    digest = hashlib.sha256()
    for path in sorted(directory.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def clear_stale(directory: Path, cache: Path) -> bool:
    """Delete numba's cache files (``*.nbi``, ``*.nbc``) in ``cache`` unless they were
    compiled from the present sources of ``directory`` (the digest in ``cache / STAMP``),
    then record the present digest.  Returns whether files were deleted (or there was no
    record).  A cache that cannot be written is left alone: numba then compiles in memory.
    """
    digest = sources_digest(directory)
    stamp = cache / STAMP
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for path in cache.glob("*.nb[ci]"):
            path.unlink(missing_ok=True)
        cache.mkdir(parents=True, exist_ok=True)
        temporary = cache / f"{STAMP}.{os.getpid()}"
        temporary.write_text(digest)
        os.replace(temporary, stamp)
    except OSError:
        pass
    return True


def _cache_directory() -> Path:
    """Where numba caches the kernels of this package (its in-tree ``__pycache__``, or the
    user-wide or ``NUMBA_CACHE_DIR`` one where that is not writable or is set).
    """
    try:
        from numba.core.caching import FunctionCache

        return Path(FunctionCache(kernel)._cache_path)
    except (ImportError, AttributeError, RuntimeError):     # numba's internals moved
        return Path(__file__).parent / "__pycache__"


if not PARALLEL:
    clear_stale(Path(__file__).parent, _cache_directory())
