"""``rheoframe fit SPEC.toml --out DIR``: fit a model to data files described by a spec.

See :mod:`rheoframe.fit.spec` for the spec format and ``docs/fitting.md`` for examples.

Exit status: 0 after a converged fit; 2, with one line naming the problem, for a bad spec
or data, for fewer data values than varied parameters (refused before fitting), and for a
fit that did not converge (``success = False``, e.g. at ``max_nfev``: its outputs are still
written, flagged in ``report.txt`` and ``parameters.json``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_subparser", "run"]


def run(args: argparse.Namespace) -> int:
    """Run a fit from parsed arguments; prints the report, writes ``args.out``."""
    from rheoframe.fit.output import write_outputs
    from rheoframe.fit.solve import fit
    from rheoframe.fit.spec import problem_from_spec

    problem, options = problem_from_spec(args.spec)
    k = len(problem.vary)
    if problem.n_points < k:
        raise ValueError(f"{args.spec}: {problem.n_points} data value(s) for {k} varied "
                         f"parameters {problem.vary}: the data cannot determine them; add "
                         f"data or vary at most {problem.n_points}")
    starts = args.starts if args.starts is not None else int(options.get("starts", 1))
    seed = args.seed if args.seed is not None else int(options.get("seed", 0))
    result = fit(problem, starts=starts, seed=seed, max_nfev=options.get("max_nfev"),
                 scale_covariance=options.get("scale_covariance"))
    write_outputs(problem, result, args.out, figures=not args.no_figures)
    print(result.report(), end="")
    print(f"wrote {Path(args.out) / 'parameters.json'}")
    if not result.success:
        raise SystemExit(f"the fit did not converge: {result.message} (the outputs in "
                         f"{args.out} are flagged; raise [options] max_nfev or start "
                         f"elsewhere)")
    if args.posterior is not None:
        from rheoframe.fit.bayes import corner_plot, sample_posterior

        post = sample_posterior(problem, result, steps=args.posterior, seed=seed)
        post.save(Path(args.out) / "posterior.npz")
        corner_plot(post, Path(args.out) / "corner.png")
        print(f"wrote {Path(args.out) / 'posterior.npz'}")
    return 0


def _posterior_steps(text: str) -> int:
    """``--posterior STEPS``: an integer >= :data:`~rheoframe.fit.bayes.MIN_STEPS`, as
    :func:`~rheoframe.fit.bayes.sample_posterior` takes (leave the flag out for none).
    """
    from rheoframe.fit.bayes import MIN_STEPS

    try:
        steps = int(text)
    except ValueError:
        steps = None
    if steps is None or steps < MIN_STEPS:
        raise argparse.ArgumentTypeError(f"STEPS must be an integer >= {MIN_STEPS}, got "
                                         f"{text!r} (leave --posterior out for no posterior)")
    return steps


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
    p.add_argument("--posterior", type=_posterior_steps, default=None, metavar="STEPS",
                   help="also sample the posterior with emcee for STEPS >= 10 steps "
                        "(extra 'bayes'); writes posterior.npz and corner.png")
    p.set_defaults(func=lambda args: run(args))
    return p
