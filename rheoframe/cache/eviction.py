"""A bounded cache: entries listed by last use, least recently used ones evicted."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from pathlib import Path
from typing import Any

from rheoframe.cache.directory import cache_dir, owned_files

__all__ = ["DEFAULT_MAX_MB", "CacheEntry", "max_bytes", "entries", "evict", "clear",
           "describe"]

DEFAULT_MAX_MB = 512.0
_STALE_TMP_S = 3600.0                 # temporary files older than this are from dead writers


def max_bytes() -> int:
    """The size bound in bytes, from ``$RHEOFRAME_CACHE_MAX_MB`` (default 512 MB).

    Raises
    ------
    ValueError
        If the variable is set but is not a finite number > 0.
    """
    text = os.environ.get("RHEOFRAME_CACHE_MAX_MB", "")
    if not text:
        return int(DEFAULT_MAX_MB * 1e6)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value < float("inf")):
        raise ValueError(f"RHEOFRAME_CACHE_MAX_MB = {text!r} must be a finite number of "
                         f"megabytes > 0")
    return int(value * 1e6)


@dataclasses.dataclass(frozen=True)
class CacheEntry:
    """One cache entry: its generated module and the files cached beside it.

    Attributes
    ----------
    stem : str
        ``<prefix>_<key>``.
    files : tuple of Path
        Every file of the entry.
    size : int
        Their total size, bytes.
    last_used : float
        When it was last loaded (seconds since the epoch).
    """

    stem: str
    files: tuple[Path, ...]
    size: int
    last_used: float


def entries(directory: Path | None = None) -> list[CacheEntry]:
    """The cache's entries, least recently used first.

    Parameters
    ----------
    directory : Path, optional
        The cache directory (default: :func:`~rheoframe.cache.cache_dir`).

    Returns
    -------
    list of CacheEntry
        One per entry: its stem, files, size and last use.
    """
    directory = cache_dir() if directory is None else directory
    groups: dict[str, list[tuple[Path, os.stat_result]]] = {}
    for p in owned_files(directory):
        if p.name.endswith(".tmp"):
            continue
        with contextlib.suppress(FileNotFoundError):
            groups.setdefault(p.name.split(".")[0], []).append((p, p.stat()))
    out = [CacheEntry(stem, tuple(p for p, _ in files), sum(s.st_size for _, s in files),
                      max(s.st_mtime for _, s in files))
           for stem, files in groups.items()]
    return sorted(out, key=lambda e: (e.last_used, e.stem))


def _remove(files: tuple[Path, ...]) -> None:
    for p in files:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()


def evict(limit: int | None = None, keep: set[str] | frozenset[str] = frozenset(),
          directory: Path | None = None) -> int:
    """Remove least recently used entries until the cache holds at most ``limit`` bytes.

    Also removes temporary files left by writers that died (older than an hour).

    Parameters
    ----------
    limit : int, optional
        Size bound in bytes (default: :func:`max_bytes`).
    keep : set of str
        Stems of entries never to remove (the one just written).
    directory : Path, optional
        The cache directory (default: :func:`~rheoframe.cache.cache_dir`).

    Returns
    -------
    int
        The number of entries removed.
    """
    directory = cache_dir() if directory is None else directory
    limit = max_bytes() if limit is None else limit
    now = time.time()
    for p in owned_files(directory):
        with contextlib.suppress(FileNotFoundError):
            if p.name.endswith(".tmp") and now - p.stat().st_mtime > _STALE_TMP_S:
                p.unlink()
    found = entries(directory)
    total = sum(e.size for e in found)
    removed = 0
    for entry in found:
        if total <= limit:
            break
        if entry.stem in keep:
            continue
        _remove(entry.files)
        total -= entry.size
        removed += 1
    return removed


def clear(directory: Path | None = None) -> tuple[int, int]:
    """Remove every entry: only files the cache owns (names starting with ``rf_``).

    Parameters
    ----------
    directory : Path, optional
        The cache directory (default: :func:`~rheoframe.cache.cache_dir`).

    Returns
    -------
    tuple of int
        ``(entries removed, bytes freed)``.
    """
    directory = cache_dir() if directory is None else directory
    found = entries(directory)
    for entry in found:
        _remove(entry.files)
    for p in owned_files(directory):                 # temporary files
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return len(found), sum(e.size for e in found)


def describe(directory: Path | None = None) -> dict[str, Any]:
    """Summary of the cache.

    Parameters
    ----------
    directory : Path, optional
        The cache directory (default: :func:`~rheoframe.cache.cache_dir`).

    Returns
    -------
    dict
        ``directory`` (str), ``entries`` (int), ``bytes`` (int, total size) and
        ``max_bytes`` (int, the bound).
    """
    directory = cache_dir() if directory is None else directory
    found = entries(directory)
    return {"directory": str(directory), "entries": len(found),
            "bytes": sum(e.size for e in found), "max_bytes": max_bytes()}
