"""Startup of planar extension of the vertex model in a Kraynik-Reinelt box: cost and response.

Per cell count, ``p0`` and rate: the wall seconds per unit Hencky strain (the rest state is
built before the clock starts; numba's compilation is warmed up on a 16-cell run), the T1s
per cell per unit Hencky strain, and the means over the second half of the run of
``stress_xx - stress_yy``, the extensional viscosity ``(S_xx - S_yy) / rate``, the shape
index and ``orientation_xx - orientation_yy``.  Prints a table and saves a plot of the three
observables against Hencky strain (``--plot``).

Usage::

    python benchmarks/vertex_extension.py                          # 64 and 256 cells, p0 3.8
    python benchmarks/vertex_extension.py --cells 64 --p0 3.7 3.8 3.9 --rates 1e-2 1e-3
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def run(n_cells: int, p0: float, rate: float, strain: float, outputs: int, seed: int) -> dict:
    """One startup of planar extension: the response and its cost."""
    import rheoframe as rf
    from rheoframe.models.vertex import VertexModel

    model = VertexModel(p0, n_cells=n_cells, seed=seed)
    model.rest_state()
    start = time.perf_counter()
    response = rf.protocols.PlanarExtension(rate=rate, strain=strain, n=outputs).run(model)
    wall = time.perf_counter() - start
    half = slice(outputs // 2, None)
    s, o = response.stress, response["orientation"]
    n1 = s[:, 0, 0] - s[:, 1, 1]
    hencky = response.strain
    t1 = response["t1_count"]
    return {
        "cells": n_cells, "p0": p0, "rate": rate, "strain": strain,
        "s_per_hencky": wall / strain,
        "t1_rate": (t1[-1] - t1[outputs // 2]) / ((hencky[-1] - hencky[outputs // 2]) * n_cells),
        "n1": float(n1[half].mean()), "viscosity": float(n1[half].mean() / rate),
        "shape_index": float(response["perimeter"][half].mean()),
        "orientation": float((o[half, 0, 0] - o[half, 1, 1]).mean()),
        "curves": (hencky, n1, response["perimeter"], o[:, 0, 0] - o[:, 1, 1]),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--p0", type=float, nargs="+", default=[3.8])
    parser.add_argument("--rates", type=float, nargs="+", default=[1e-2])
    parser.add_argument("--strain", type=float, default=5.0, help="Hencky strain (default 5)")
    parser.add_argument("--n", type=int, default=51, help="outputs (default 51)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plot", type=Path, default=Path("vertex_extension.png"))
    args = parser.parse_args()
    run(16, 3.8, 0.1, 0.2, 3, 0)  # compile
    rows = []
    head = (f"{'cells':>6} {'p0':>5} {'rate':>8} {'s/Hencky':>9} {'T1/cell/H':>9} "
            f"{'Sxx-Syy':>9} {'eta_E':>9} {'p':>7} {'Qxx-Qyy':>8}")  # fmt: skip
    print(head, flush=True)
    for cells in args.cells:
        for p0 in args.p0:
            for rate in args.rates:
                r = run(cells, p0, rate, args.strain, args.n, args.seed)
                rows.append(r)
                print(f"{cells:>6} {p0:>5.2f} {rate:>8.1e} {r['s_per_hencky']:>9.1f} "
                      f"{r['t1_rate']:>9.3f} {r['n1']:>9.4f} {r['viscosity']:>9.3g} "
                      f"{r['shape_index']:>7.4f} {r['orientation']:>8.4f}", flush=True)
    print("(wall seconds on the machine this ran on; a loaded machine runs slower)")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5), constrained_layout=True)
    for r in rows:
        label = f"N={r['cells']}, p0={r['p0']:g}, rate={r['rate']:g}"
        for ax, y in zip(axes, r["curves"][1:], strict=True):
            ax.plot(r["curves"][0], y, label=label)
    for ax, name in zip(axes, ("S_xx - S_yy", "shape index p", "Q_xx - Q_yy"), strict=True):
        ax.set_xlabel("Hencky strain")
        ax.set_ylabel(name)
    axes[0].legend(fontsize=7)
    fig.savefig(args.plot, dpi=120)
    print(f"saved {args.plot}")


if __name__ == "__main__":
    main()
