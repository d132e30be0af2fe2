"""Where the cache lives and which of its files are the cache's own."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["ENTRY_PREFIX", "cache_dir", "owned_files"]

ENTRY_PREFIX = "rf_"                  # every file the cache owns starts with this


def cache_dir() -> Path:
    """Directory of the generated modules (created on demand).

    ``$RHEOFRAME_CACHE_DIR``, else ``$XDG_CACHE_HOME/rheoframe``, else ``~/.cache/rheoframe``.

    Raises
    ------
    OSError
        One line naming the variable, the path and the problem, e.g.
        ``NotADirectoryError("RHEOFRAME_CACHE_DIR=/tmp/x is a file, not a directory")``.
    """
    from rheoframe.validation import writable_directory

    root = os.environ.get("RHEOFRAME_CACHE_DIR")
    if root:
        label = f"RHEOFRAME_CACHE_DIR={root}"
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = xdg or Path.home() / ".cache"
        root = str(Path(base) / "rheoframe")
        label = f"the cache directory {root}" + (" (from XDG_CACHE_HOME)" if xdg else "")
    return writable_directory(root, label, writable=False)


def owned_files(directory: Path) -> Iterator[Path]:
    """The files in ``directory`` and its ``__pycache__`` whose names start with
    :data:`ENTRY_PREFIX` (entries, their compiled files, temporary files).
    """
    for folder in (directory, directory / "__pycache__"):
        if folder.is_dir():
            yield from (p for p in folder.iterdir()
                        if p.name.startswith(ENTRY_PREFIX) and p.is_file())
