"""Work-precision of the vertex time steppers: wall time against the deviation of
ensemble-averaged curves from a tight reference.

For each size ``N_c`` and rate ``gd`` a startup from each seed's rest state is run with
``scheme="paper"`` (explicit Euler, ``dt = 0.01 l_min / F_max``) and with the
error-controlled schemes (``"rkc"``, the default, and ``"adaptive"``) at several tolerances;
the reference is the adaptive scheme at ``position_tol = 1e-7``.  The deviation of a scheme
is the largest difference, over the output strains, between its seed-averaged shear stress
(perimeter, orientation ``sigma_xy``) and the reference's, relative to the largest reference
shear stress (absolute for the perimeter).  The run-to-run noise is the standard error of the
seed average of the reference.  Rest states and compilation are excluded from the wall times;
``--interleave`` times the paper scheme again after the others, to show the load's drift.

Also prints the cost estimate of the paper's Fig. 2 left (N_c = 4096, gd = 1e-3, strain 10,
11 values of p0) for each scheme, from the cost per unit strain over the second half of a
startup to ``--estimate-strain`` at ``--estimate-cells`` (the difference of two runs).

Usage::

    python benchmarks/vertex_work_precision.py --cells 256 --rates 1e-2 1e-3 --strain 0.5
    python benchmarks/vertex_work_precision.py --cells 1024 --rates 1e-2 --strain 0.3 --seeds 0 1
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(n: int, rate: float, strain: float, seeds: list[int], p0: float, **kw) -> dict:
    from rheoframe.flow import Flow
    from rheoframe.models.vertex import VertexModel

    times = np.linspace(0.0, strain, 21) / rate
    curves = {"stress": [], "perimeter": [], "orientation": []}
    wall = steps = 0.0
    for seed in seeds:
        model = VertexModel(p0, n_cells=n, seed=seed, **kw)
        model.rest_state()
        start = time.perf_counter()
        r = model.respond(Flow.simple_shear(rate), times)
        wall += time.perf_counter() - start
        steps += r.info["steps"]
        curves["stress"].append(r.shear_stress)
        curves["perimeter"].append(r["perimeter"])
        curves["orientation"].append(r["orientation"][:, 0, 1])
    out = {k: np.array(v) for k, v in curves.items()}
    out.update(wall=wall, steps=steps)
    return out


def deviation(a: dict, ref: dict) -> dict:
    scale = np.max(np.abs(ref["stress"].mean(axis=0)))
    oscale = np.max(np.abs(ref["orientation"].mean(axis=0)))
    return {
        "stress": np.max(np.abs(a["stress"].mean(0) - ref["stress"].mean(0))) / scale,
        "perimeter": np.max(np.abs(a["perimeter"].mean(0) - ref["perimeter"].mean(0))),
        "orientation": np.max(np.abs(a["orientation"].mean(0) - ref["orientation"].mean(0)))
        / oscale,
    }


def noise(ref: dict) -> dict:
    k = ref["stress"].shape[0]
    se = {name: np.max(ref[name].std(axis=0, ddof=1)) / np.sqrt(k) for name in ref if
          name in ("stress", "perimeter", "orientation")}  # fmt: skip
    se["stress"] /= np.max(np.abs(ref["stress"].mean(axis=0)))
    se["orientation"] /= np.max(np.abs(ref["orientation"].mean(axis=0)))
    return se


def estimate(n: int, p0: float, strain: float, schemes: list[str]) -> None:
    """Wall time per unit strain at gd = 1e-3 over the second half of a startup to
    ``strain`` (past the yield: the flowing state that dominates a strain of 10) -> the
    Fig. 2 left cost.
    """
    from rheoframe.flow import Flow
    from rheoframe.models.vertex import VertexModel

    print(f"\nFig. 2 left estimate (N_c = {n}, gd = 1e-3, strain 10, 11 values of p0), from "
          f"strains {strain / 2:g}..{strain:g} of a startup at p0 = {p0}:")  # fmt: skip
    for scheme in schemes:
        cost = []
        for end in (strain / 2, strain):
            model = VertexModel(p0, n_cells=n, seed=0, scheme=scheme)
            model.rest_state()
            start = time.perf_counter()
            r = model.respond(Flow.simple_shear(1e-3), np.array([0.0, end / 1e-3]))
            cost.append((time.perf_counter() - start, r.info["steps"]))
        per_strain = (cost[1][0] - cost[0][0]) / (strain / 2)
        steps = (cost[1][1] - cost[0][1]) / (strain / 2)
        total = per_strain * 10 * 11
        print(f"  {scheme:>8}: {steps:10.3g} steps and {per_strain:8.1f} s per unit strain "
              f"-> {total / 3600:8.2f} h for the figure (one core)", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, nargs="+", default=[256])
    parser.add_argument("--rates", type=float, nargs="+", default=[1e-2, 1e-3])
    parser.add_argument("--strain", type=float, default=0.5)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--p0", type=float, default=3.8)
    parser.add_argument("--tols", type=float, nargs="+", default=[1e-3, 1e-4, 1e-5])
    parser.add_argument("--schemes", nargs="+", default=["adaptive", "rkc"],
                        choices=["adaptive", "rkc"], help="error-controlled schemes to time")
    parser.add_argument("--interleave", action="store_true",
                        help="time the paper scheme again after the others (load drift)")
    parser.add_argument("--estimate-cells", type=int, default=0,
                        help="also estimate the Fig. 2 cost at this size (0: skip)")  # fmt: skip
    parser.add_argument("--estimate-strain", type=float, default=1.0)
    parser.add_argument("--estimate-schemes", nargs="+", default=["paper", "adaptive", "rkc"])
    parser.add_argument("--json", default=None, help="append the rows to this JSON-lines file")
    parser.add_argument("--plot", default=str(ROOT / "docs" / "vertex_work_precision.png"))
    args = parser.parse_args()
    print(f"# 1-min load average {os.getloadavg()[0]:.2f}; p0 = {args.p0}, seeds {args.seeds}, "
          f"strain {args.strain}")  # fmt: skip
    for scheme in ("paper", "adaptive", "rkc"):  # compile every scheme
        run(16, 0.1, 0.1, [0], args.p0, scheme=scheme)
    rows = []
    print(f"{'N_c':>5} {'rate':>6} {'scheme':>16} {'steps':>9} {'wall s':>8} {'dev stress':>10} "
          f"{'dev p':>8} {'dev sigma':>9}   speed-up vs paper (mean)")  # fmt: skip
    for n in args.cells:
        for rate in args.rates:
            ref = run(n, rate, args.strain, args.seeds, args.p0, scheme="adaptive",
                      position_tol=1e-7)
            paper = run(n, rate, args.strain, args.seeds, args.p0, scheme="paper")
            results = [("paper", paper)] + [
                (f"{scheme} {tol:g}", run(n, rate, args.strain, args.seeds, args.p0,
                                          scheme=scheme, position_tol=tol))
                for tol in args.tols for scheme in args.schemes
            ]  # fmt: skip
            if args.interleave:  # the paper scheme again, last: the load's drift over the rows
                results.append(("paper (again)", run(n, rate, args.strain, args.seeds, args.p0,
                                                     scheme="paper")))  # fmt: skip
            # speed-ups against the mean paper time (both runs with --interleave)
            paper_wall = np.mean([res["wall"] for name, res in results if name.startswith("paper")])
            se = noise(ref)
            print(f"{n:>5} {rate:>6.0e} {'noise (1 SE)':>16} {'':>9} {'':>8} "
                  f"{se['stress']:>10.2e} {se['perimeter']:>8.1e} {se['orientation']:>9.2e}")
            for name, res in results:
                dev = deviation(res, ref)
                print(f"{n:>5} {rate:>6.0e} {name:>16} {res['steps']:>9.0f} {res['wall']:>8.2f} "
                      f"{dev['stress']:>10.2e} {dev['perimeter']:>8.1e} {dev['orientation']:>9.2e}"
                      f"   {paper_wall / res['wall']:6.1f}x", flush=True)  # fmt: skip
                rows.append(dict(n_cells=n, rate=rate, scheme=name, steps=res["steps"],
                                 wall=res["wall"], noise=se, **{f"dev_{k}": v for k, v in
                                                                dev.items()}))  # fmt: skip
    if args.json:
        with open(args.json, "a") as fh:
            for row in rows:
                fh.write(json.dumps(row, default=float) + "\n")
    if args.estimate_cells:
        estimate(args.estimate_cells, args.p0, args.estimate_strain, args.estimate_schemes)
    _plot(rows, args.plot)


def _plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    cases = sorted({(r["n_cells"], r["rate"]) for r in rows})
    fig, axes = plt.subplots(1, len(cases), figsize=(4 * len(cases), 3.5), squeeze=False)
    for ax, (n, rate) in zip(axes[0], cases, strict=True):
        sel = [r for r in rows if (r["n_cells"], r["rate"]) == (n, rate)]
        for r in sel:
            marker = {"paper": "s", "rkc": "^"}.get(r["scheme"].split()[0], "o")
            ax.loglog(r["wall"], max(r["dev_stress"], 1e-8), marker, label=r["scheme"])
        ax.axhline(sel[0]["noise"]["stress"], color="gray", ls="--", label="noise (1 SE)")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(f"$N_c$ = {n}, $\\dot\\gamma$ = {rate:g}")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("deviation of mean shear stress")
        ax.legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    print(f"plot: {path}")


if __name__ == "__main__":
    main()
