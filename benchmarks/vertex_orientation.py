"""The orientation tensor's normalisations against the continuum model's quasistatic limit.

The paper quotes ``lim_{gd -> 0} sigma_xy = 1/beta = 0.5``.  This measures the plateau of the
cell-averaged ``sigma_xy`` (mean over strain >= ``--from``) in athermal quasistatic shear
under each normalisation of :data:`rheoframe.models.vertex.observables.ORIENTATIONS`, and
the factor by which each must be scaled to reach 0.5.

Usage::

    python benchmarks/vertex_orientation.py --cells 64 --p0 3.6 4.0 --seeds 0 1 --strain 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    from rheoframe.models.vertex import QuasistaticShear, VertexModel
    from rheoframe.models.vertex.observables import ORIENTATIONS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, nargs="+", default=[64])
    parser.add_argument("--p0", type=float, nargs="+", default=[3.6, 4.0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--strain", type=float, default=2.0)
    parser.add_argument("--step", type=float, default=0.02)
    parser.add_argument("--from", dest="start", type=float, default=1.0)
    args = parser.parse_args()
    names = list(ORIENTATIONS)
    print(f"# quasistatic shear to strain {args.strain} in steps of {args.step}; plateau = mean "
          f"over strain >= {args.start}; factor = 0.5 / plateau")  # fmt: skip
    print(f"{'N_c':>5} {'p0':>5} {'seeds':>5} {'sigma_xy plateau, mean (spread)':>56} "
          f"{'tr paper':>8}")  # fmt: skip
    print(" " * 17 + "".join(f"{n:>19}" for n in names))
    for n in args.cells:
        for p0 in args.p0:
            plateaus = {name: [] for name in names}
            trace = []
            start = time.perf_counter()
            for seed in args.seeds:
                r = QuasistaticShear(args.strain, args.step).run(
                    VertexModel(p0, n_cells=n, seed=seed)
                )
                late = r.strain >= args.start
                for name in names:
                    plateaus[name].append(r[f"orientation_{name}"][late, 0, 1].mean())
                trace.append(np.trace(r["orientation_paper"][late], axis1=1, axis2=2).mean())
            cells = "".join(
                f"{np.mean(v):>9.4f} ({np.ptp(v):.3f})" for v in plateaus.values()
            )
            print(f"{n:>5} {p0:>5.2f} {len(args.seeds):>5} {cells} {np.mean(trace):>8.3f}  "
                  f"[{time.perf_counter() - start:.0f} s]", flush=True)  # fmt: skip
            print(" " * 17 + "".join(
                f"{'x' + format(0.5 / np.mean(v), '.2f'):>19}" for v in plateaus.values()
            ), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
