"""``rheoframe cache info|clear``: inspect or empty the compiled-code cache."""

from __future__ import annotations

import argparse
import time

from rheoframe import cache

__all__ = ["add_subparser"]


def _megabytes(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def _info(args: argparse.Namespace) -> None:
    summary = cache.describe()
    print(f"directory: {summary['directory']}")
    print(f"entries:   {summary['entries']}")
    print(f"size:      {_megabytes(summary['bytes'])} of at most "
          f"{_megabytes(summary['max_bytes'])} (RHEOFRAME_CACHE_MAX_MB)")
    if args.entries:
        for entry in reversed(cache.entries()):
            used = time.strftime("%Y-%m-%d %H:%M", time.localtime(entry.last_used))
            print(f"  {entry.stem}  {_megabytes(entry.size):>9}  last used {used}")


def _clear(args: argparse.Namespace) -> None:
    directory = cache.cache_dir()
    n, size = cache.clear(directory)
    print(f"removed {n} entries ({_megabytes(size)}) from {directory}")


def add_subparser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``cache`` command (``info``, ``clear``) to the ``rheoframe`` command line.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The ``cache`` parser.
    """
    parser = subparsers.add_parser(
        "cache", help="inspect or clear the compiled-code cache",
        description="The cache of generated and compiled model code: $RHEOFRAME_CACHE_DIR, "
                    "else $XDG_CACHE_HOME/rheoframe, else ~/.cache/rheoframe; at most "
                    "$RHEOFRAME_CACHE_MAX_MB megabytes (default "
                    f"{cache.DEFAULT_MAX_MB:g}), least recently used entries evicted first.")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    info = actions.add_parser("info", help="where the cache is, its entries and size")
    info.add_argument("--entries", action="store_true", help="list every entry")
    info.set_defaults(func=_info)
    clear = actions.add_parser("clear", help="remove every entry")
    clear.set_defaults(func=_clear)
    return parser
