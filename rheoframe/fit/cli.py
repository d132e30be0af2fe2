"""``rheoframe fit SPEC.toml --out DIR``: fit a model to data files described by a spec.

See :mod:`rheoframe.fit.spec` for the spec format and ``docs/fitting.md`` for examples.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_subparser", "run"]


def run(args: argparse.Namespace) -> int:
    """Run a fit from parsed arguments; prints the report, writes ``args.out``."""
    from .output import write_outputs
    from .solve import fit
    from .spec import problem_from_spec

    problem, options = problem_from_spec(args.spec)
    starts = args.starts if args.starts is not None else int(options.get("starts", 1))
    seed = args.seed if args.seed is not None else int(options.get("seed", 0))
    result = fit(problem, starts=starts, seed=seed, max_nfev=options.get("max_nfev"))
    write_outputs(problem, result, args.out, figures=not args.no_figures)
    if args.posterior:
        from .bayes import corner_plot, sample_posterior

        post = sample_posterior(problem, result, steps=args.posterior, seed=seed)
        post.save(Path(args.out) / "posterior.npz")
        corner_plot(post, Path(args.out) / "corner.png")
    print(result.report(), end="")
    print(f"wrote {Path(args.out) / 'parameters.json'}")
    return 0


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Register ``fit`` on the ``rheoframe`` command's subparsers."""
    p = subparsers.add_parser("fit", help="fit a model to data (TOML spec)",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", help="fit spec (TOML)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--starts", type=int, default=None,
                   help="number of starts (multi-start; default: the spec's, else 1)")
    p.add_argument("--seed", type=int, default=None, help="seed of the random starts")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--posterior", type=int, default=0, metavar="STEPS",
                   help="also sample the posterior with emcee for STEPS steps "
                        "(extra 'bayes'); writes posterior.npz and corner.png")
    p.set_defaults(func=lambda args: run(args))
    return p
