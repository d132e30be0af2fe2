"""The ``rheoframe`` command line."""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["main"]


def _figures(args) -> None:
    from .figures import main

    main(args.out, n=args.n)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rheoframe", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    fig = sub.add_parser("figures", help="reproduce the paper's continuum figures (PNG + CSV)")
    fig.add_argument("--out", default="figures", help="output directory (default: figures)")
    fig.add_argument("--n", type=int, default=2001, help="outputs per startup curve")
    fig.set_defaults(func=_figures)
    try:
        from .models.vertex.cli import add_subparser
    except ImportError:
        pass
    else:
        add_subparser(sub)
    from .fit.cli import add_subparser as add_fit
    from .fit.paper import add_subparser as add_paper

    add_fit(sub)
    add_paper(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    start = time.perf_counter()
    args = build_parser().parse_args(argv)
    args.func(args)
    print(f"rheoframe {args.command}: {time.perf_counter() - start:.2f} s in total",
          file=sys.stderr)
    return 0
