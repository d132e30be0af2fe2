"""The ``rheoframe`` command line."""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rheoframe", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    from .figures import add_subparser as add_figures

    add_figures(sub)
    try:
        from .models.vertex.cli import add_subparser
    except ImportError:
        pass
    else:
        add_subparser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    start = time.perf_counter()
    args = build_parser().parse_args(argv)
    args.func(args)
    print(f"rheoframe {args.command}: {time.perf_counter() - start:.2f} s in total",
          file=sys.stderr)
    return 0
