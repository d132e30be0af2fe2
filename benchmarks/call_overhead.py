"""What a public-API call costs beyond its compiled kernel.

Times ``Startup(rate=1e-3, strain=10, n=2001).run(model)`` on the tissue model layer by
layer, interleaved in one process so that machine drift hits all of them alike:

- ``kernel only``: the compiled Rosenbrock kernel called directly, with the arguments the
  public call passes it (captured once from a real call);
- ``solver.solve``: the solver object around it (tolerance vectors, statistics, events);
- ``model.respond``: the material's public ``respond(flow, times)`` (validation, state,
  compiled system, packing, the kernel, stresses, fields, the ``Response``);
- ``warm call``: the public call on one model object, again and again;
- ``new instance``: the public call on a new ``TissueModel(p0=...)`` each time, as fits and
  parameter scans make (construction included).

Every call is timed on its own (``--repeat`` rounds of ``--calls`` calls of each case, the
cases taking turns); each row gives the fastest call, the 10th percentile and the median.
On a shared machine most calls are interrupted by other processes, so the fastest calls
are the measure of the code and the median the measure of the machine; ``overhead`` is
the row's 10th percentile minus the kernel's.  ``--tree DIR`` times the rheoframe of another
source tree (its pyproject's ``package-dir``), e.g. an older revision exported with ``git
archive``, so before and after run on the same machine one after the other.

Usage::

    RHEOFRAME_CACHE_DIR=/tmp/rfcache python benchmarks/call_overhead.py
    RHEOFRAME_CACHE_DIR=/tmp/rfcache python benchmarks/call_overhead.py --profile
    git archive dd2d2ed | tar -x -C /tmp/before
    RHEOFRAME_CACHE_DIR=/tmp/rfcache python benchmarks/call_overhead.py --tree /tmp/before
"""

from __future__ import annotations

import argparse
import cProfile
import importlib.util
import os
import pstats
import statistics
import sys
import time
import tomllib

P0 = 3.7
rf = None                  # rheoframe, imported by main() from the installed or a given tree


def use_tree(root: str) -> None:
    """Import rheoframe from the source tree ``root`` (ahead of any installed copy)."""
    with open(os.path.join(root, "pyproject.toml"), "rb") as fh:
        dirs = tomllib.load(fh)["tool"]["setuptools"]["package-dir"]

    class TreeFinder:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name not in dirs:
                return None
            where = os.path.join(root, dirs[name])
            return importlib.util.spec_from_file_location(
                name, os.path.join(where, "__init__.py"), submodule_search_locations=[where])

    sys.meta_path.insert(0, TreeFinder)


def startup():
    return rf.protocols.Startup(rate=1e-3, strain=10.0, n=2001)


def replay(owner, name: str, run):
    """A function repeating the call of ``owner.name`` that ``run()`` makes, with the same
    arguments (captured by wrapping the attribute for one run).
    """
    inner, captured = getattr(owner, name), {}

    def record(*args, **kwargs):
        captured.update(args=args, kwargs=kwargs)
        return inner(*args, **kwargs)

    setattr(owner, name, record)
    try:
        run()
    finally:
        setattr(owner, name, inner)
    args, kwargs = captured["args"], captured["kwargs"]
    return lambda: inner(*args, **kwargs)


def layers(model) -> dict:
    """The call at each layer, innermost first, with the arguments the public call passes."""
    from rheoframe.solving.bind import bind

    protocol = startup()
    protocol.run(model)                                   # compile, fill the memos
    system = bind(model, protocol.flow).system
    run = lambda: protocol.run(model)                     # noqa: E731
    return {"kernel only": replay(system.module, "rosenbrock", run),
            "solver.solve": replay(rf.solvers.Rosenbrock, "solve", run),
            "model.respond": replay(type(model), "respond", run)}


def per_call(f, calls: int) -> list[float]:
    """The times of ``calls`` calls of ``f``, each on its own."""
    clock, out = time.perf_counter, []
    for _ in range(calls):
        start = clock()
        f()
        out.append(clock() - start)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=15, help="rounds (default 15)")
    parser.add_argument("--calls", type=int, default=200, help="calls per round (200)")
    parser.add_argument("--profile", action="store_true",
                        help="also print a cProfile of the new-instance call")
    parser.add_argument("--tree", help="time the rheoframe of this source tree")
    args = parser.parse_args()
    if args.tree:
        use_tree(args.tree)
    global rf
    import rheoframe

    rf = rheoframe
    print(f"rheoframe {rheoframe.__version__} from {os.path.dirname(rheoframe.__file__)}")

    model = rf.models.TissueModel(p0=P0)
    protocol = startup()
    cases = {
        **layers(model),
        "warm call": lambda: protocol.run(model),
        "new instance": lambda: protocol.run(rf.models.TissueModel(p0=P0)),
        "new instance, new protocol": lambda: startup().run(rf.models.TissueModel(p0=P0)),
    }
    for f in cases.values():
        per_call(f, 20)
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.repeat):
        for name, f in cases.items():
            samples[name] += per_call(f, args.calls)
    kernel = statistics.quantiles(samples["kernel only"], n=10)[0]
    print(f"Startup(rate=1e-3, strain=10, n=2001) on TissueModel(p0={P0}), "
          f"{args.repeat} rounds of {args.calls} calls")
    print(f"{'case':<28} {'fastest ms':>10} {'p10 ms':>8} {'median ms':>10} "
          f"{'overhead us':>12}")
    for name, values in samples.items():
        p10 = statistics.quantiles(values, n=10)[0]
        print(f"{name:<28} {min(values) * 1e3:>10.3f} {p10 * 1e3:>8.3f} "
              f"{statistics.median(values) * 1e3:>10.3f} {(p10 - kernel) * 1e6:>12.1f}")
    if args.profile:
        profiler = cProfile.Profile()
        f = cases["new instance, new protocol"]
        profiler.enable()
        for _ in range(2000):
            f()
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main()
