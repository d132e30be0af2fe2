"""T1 handling: rest-state convergence, quasistatic and slow dynamic shear of the liquid.

Compares ``t1_rule="always"`` (every edge below ``l_c`` flipped, the paper's text) with the
default ``t1_rule="energy"`` (a T1 kept only where it lowers the energy of its four cells):

- ``rest``: FIRE relaxation of the rest state for p0 = 3.5..4.2 (converged, FIRE steps, T1s);
- ``aqs``: athermal quasistatic shear of the liquid (T1 per cell per unit strain, converged
  strain steps);
- ``flow``: overdamped shear at low rates (steady stress, T1 per cell per unit strain).

Usage::

    python benchmarks/vertex_t1.py rest --cells 64 256 --seeds 0 1 2
    python benchmarks/vertex_t1.py aqs --cells 64 --p0 4.0 --strain 0.5 --step 0.005
    python benchmarks/vertex_t1.py flow --cells 64 --p0 4.0 --rates 1e-2 1e-3 1e-4
"""

from __future__ import annotations

import argparse
import time

import numpy as np

RULES = ("always", "energy")


def rest(cells: list[int], seeds: list[int], p0s: list[float], rules: tuple) -> None:
    from rheoframe.models.vertex import VertexModel

    print(f"{'N_c':>5} {'p0':>5} {'rule':>7} {'converged':>9} {'FIRE steps':>10} "
          f"{'T1s':>7} {'wall s':>7}")  # fmt: skip
    for n in cells:
        for p0 in p0s:
            for rule in rules:
                conv, steps, t1s, wall = [], [], [], 0.0
                for seed in seeds:
                    start = time.perf_counter()
                    _, r = VertexModel(p0, n_cells=n, seed=seed, t1_rule=rule).rest_state()
                    wall += time.perf_counter() - start
                    conv.append(r.converged)
                    steps.append(r.steps)
                    t1s.append(r.n_t1)
                print(f"{n:>5} {p0:>5.2f} {rule:>7} {sum(conv):>5}/{len(conv):<3} "
                      f"{int(np.median(steps)):>10} {int(np.median(t1s)):>7} "
                      f"{wall / len(seeds):>7.1f}", flush=True)  # fmt: skip


def aqs(cells: list[int], seeds: list[int], p0: float, strain: float, step: float) -> None:
    from rheoframe.models.vertex import QuasistaticShear, VertexModel

    print(f"{'N_c':>5} {'seed':>4} {'rule':>7} {'T1/cell/strain':>14} {'converged':>11} "
          f"{'sigma_xy end':>12} {'wall s':>7}")  # fmt: skip
    for n in cells:
        for seed in seeds:
            for rule in RULES:
                model = VertexModel(p0, n_cells=n, seed=seed, t1_rule=rule)
                model.rest_state()
                start = time.perf_counter()
                r = QuasistaticShear(strain, step).run(model)
                wall = time.perf_counter() - start
                rate = r["t1_count"][-1] / (n * strain)
                conv = int(r["converged"].sum())
                print(f"{n:>5} {seed:>4} {rule:>7} {rate:>14.2f} {conv:>5}/{r.strain.size:<5} "
                      f"{r.shear_stress[-1]:>12.4f} {wall:>7.1f}", flush=True)  # fmt: skip


def flow(cells: list[int], seeds: list[int], p0: float, rates: list[float], strain: float):
    from rheoframe.flow import Flow
    from rheoframe.models.vertex import VertexModel

    print(f"{'N_c':>5} {'seed':>4} {'rule':>7} {'rate':>7} {'sigma_xy':>9} {'+-':>7} "
          f"{'T1/cell/strain':>14} {'transient':>9} {'wall s':>7}")  # fmt: skip
    for n in cells:
        for seed in seeds:
            for rule in RULES:
                model = VertexModel(p0, n_cells=n, seed=seed, t1_rule=rule)
                model.rest_state()
                for rate in rates:
                    start = time.perf_counter()
                    s = model.steady_state(Flow.simple_shear(rate), strain=strain, n=101)
                    wall = time.perf_counter() - start
                    print(f"{n:>5} {seed:>4} {rule:>7} {rate:>7.0e} {s.stress[0, 1]:>9.4f} "
                          f"{s.stress_error[0, 1]:>7.4f} {float(s.fields['t1_rate']):>14.2f} "
                          f"{float(s.fields['transient_strain']):>9.2f} {wall:>7.1f}",
                          flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("rest", "aqs", "flow"))
    parser.add_argument("--cells", type=int, nargs="+", default=[64])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--p0", type=float, nargs="+", default=None)
    parser.add_argument("--rules", nargs="+", default=list(RULES), choices=RULES)
    parser.add_argument("--strain", type=float, default=0.5)
    parser.add_argument("--step", type=float, default=0.005)
    parser.add_argument("--rates", type=float, nargs="+", default=[1e-2, 1e-3])
    args = parser.parse_args()
    print(f"# {args}", flush=True)
    if args.mode == "rest":
        p0s = args.p0 or [3.5, 3.6, 3.7, 3.8, 3.9, 4.0, 4.1, 4.2]
        rest(args.cells, args.seeds, p0s, tuple(args.rules))
    elif args.mode == "aqs":
        aqs(args.cells, args.seeds, (args.p0 or [4.0])[0], args.strain, args.step)
    else:
        flow(args.cells, args.seeds, (args.p0 or [4.0])[0], args.rates, args.strain)


if __name__ == "__main__":
    main()
