"""Entries on disk: atomic writes, a per-entry lock, imports checked against their key."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys
import tempfile
import types
from collections.abc import Callable, Iterator
from pathlib import Path

from rheoframe.cache.directory import ENTRY_PREFIX, cache_dir
from rheoframe.cache.eviction import evict

__all__ = ["write_atomic", "cached_module"]


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically.

    The text goes to a temporary file beside ``path``, is flushed to disk and renamed into
    place: concurrent readers see all of it or nothing, and a crash leaves no partial file
    under ``path``.

    Parameters
    ----------
    path : Path
        Destination; its directory must exist.
    text : str
        Content, written as UTF-8.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f"{ENTRY_PREFIX}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive advisory lock on ``path`` (created if needed; no-op without fcntl)."""
    try:
        import fcntl
    except ImportError:                           # pragma: no cover (Windows)
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _import(path: Path, name: str, key: str) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
        if getattr(module, "CACHE_KEY", None) != key:
            raise ImportError(f"{path} does not end with its key (truncated or foreign)")
    except BaseException:
        del sys.modules[name]
        raise
    return module


def cached_module(prefix: str, key: str, generate: Callable[[], str]) -> types.ModuleType:
    """The module ``<prefix>_<key>`` from the cache, generated on a miss.

    Safe when several processes ask at once: one generates, the others wait for it.  A
    damaged entry (truncated, unreadable, not ending with its key) is regenerated.  A new
    entry triggers :func:`~rheoframe.cache.evict`.

    Parameters
    ----------
    prefix : str
        Start of the entry's name, ``rf_<something>`` (the files the cache owns start with
        ``rf_``).
    key : str
        The entry's :func:`~rheoframe.cache.key`.
    generate : callable
        ``generate() -> str``: the module's source, called only on a miss.

    Returns
    -------
    module
        The imported module (kept in ``sys.modules`` for the process).
    """
    stem = f"{prefix}_{key}"
    name = f"rheoframe_generated_{stem}"
    if name in sys.modules:
        return sys.modules[name]
    directory = cache_dir()
    path, lock = directory / f"{stem}.py", directory / f"{stem}.lock"
    for attempt in range(2):
        if not path.exists():
            with _locked(lock):
                if not path.exists():
                    write_atomic(path, generate() + f"\nCACHE_KEY = {key!r}\n")
                    evict(keep={stem})
        try:
            module = _import(path, name, key)
        except Exception:                         # damaged, foreign or evicted meanwhile
            if attempt:
                raise
            with _locked(lock):
                with contextlib.suppress(FileNotFoundError):
                    if path.exists() and not _valid(path, key):
                        path.unlink()
            continue
        with contextlib.suppress(OSError):
            os.utime(lock)                        # last use, for LRU eviction
        return module
    raise AssertionError("unreachable")


def _valid(path: Path, key: str) -> bool:
    try:
        return path.read_text(encoding="utf-8").endswith(f"\nCACHE_KEY = {key!r}\n")
    except (OSError, UnicodeDecodeError):
        return False
