"""Per-call time of each protocol's default run at two revisions, in alternating processes.

A shared or virtual machine drifts by up to 2x over minutes, so absolute times from runs an
hour apart do not compare.  This script checks the older revision out into a temporary git
worktree and times both in fresh processes, one after the other, for several rounds; each
process reports the median per-call time of every case, and the table keeps the smallest
median over the rounds (the least disturbed measurement) for each revision.

Usage::

    python benchmarks/compare_revisions.py 5e0ed98            # against the working tree
    python benchmarks/compare_revisions.py 5e0ed98 --rounds 6
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Run in each process: import the package from the revision's tree (its pyproject's
#: ``package-dir``: ``rheoframe.models`` is ``models/``, ...), ahead of any installed copy,
#: then time every case.
WORKER = r"""
import importlib.util, json, os, sys, time, tomllib
root = sys.argv[1]
with open(os.path.join(root, "pyproject.toml"), "rb") as fh:
    dirs = tomllib.load(fh)["tool"]["setuptools"]["package-dir"]

class RevisionFinder:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name not in dirs:
            return None
        where = os.path.join(root, dirs[name])
        return importlib.util.spec_from_file_location(
            name, os.path.join(where, "__init__.py"), submodule_search_locations=[where])

sys.meta_path.insert(0, RevisionFinder)
import numpy as np
import rheoframe as rf
P = rf.protocols
cases = {
    "Startup gd=1e-3": lambda m: P.Startup(1e-3, 10.0, 2001).run(m),
    "StepStrain g0=0.5": lambda m: P.StepStrain(0.5, 10.0).run(m),
    "Cessation gd=1e-2": lambda m: P.Cessation(1e-2, 5.0, 10.0).run(m),
    "PlanarExtension e=0.1": lambda m: P.PlanarExtension(0.1, 3.0).run(m),
    "Oscillatory g0=1 w=1": lambda m: P.Oscillatory(1.0, 1.0).run(m),
}
out = {"file": rf.__file__}
for p0 in (3.7, 4.0):
    m = rf.models.TissueModel(p0=p0)
    for name, f in cases.items():
        f(m); f(m)
        times, start = [], time.perf_counter()
        while len(times) < 5 or (time.perf_counter() - start < 0.4 and len(times) < 300):
            t0 = time.perf_counter(); f(m); times.append(time.perf_counter() - t0)
        out[f"{name} | {p0:.2f}"] = float(np.median(times))
print(json.dumps(out))
"""


def _time(root: Path, cache: Path) -> dict:
    env = dict(os.environ, RHEOFRAME_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", WORKER, str(root)], env=env, check=True,
                          capture_output=True, text=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if not result.pop("file").startswith(str(root)):
        raise RuntimeError(f"the worker did not import rheoframe from {root}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="the older revision (any git revision)")
    parser.add_argument("--rounds", type=int, default=4)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old_root = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                        str(old_root), args.old], check=True)
        try:
            roots = {"new": ROOT, "old": old_root}
            best: dict[str, dict[str, float]] = {"new": {}, "old": {}}
            for round_ in range(args.rounds + 1):
                for who, root in roots.items():
                    times = _time(root, Path(tmp) / f"cache-{who}")
                    if round_ == 0:                    # the first round compiles: dropped
                        continue
                    for case, t in times.items():
                        best[who][case] = min(best[who].get(case, float("inf")), t)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(old_root)], check=True)
    print(f"Per-call time, smallest median over {args.rounds} alternating rounds "
          f"(old = {args.old}, new = working tree):\n")
    print("| protocol | p0 | old ms | new ms | new / old |")
    print("|---|---|---|---|---|")
    for case, t_new in best["new"].items():
        name, p0 = case.split(" | ")
        t_old = best["old"][case]
        print(f"| {name} | {p0} | {1e3 * t_old:.3f} | {1e3 * t_new:.3f} | {t_new / t_old:.2f} |")


if __name__ == "__main__":
    main()
