"""Steady planar extension: the vertex model's extensional flow curves beside the prediction of
the continuum tissue model fitted in shear (no refit).

For each ``p0`` and extension rate ``e`` the vertex model runs a startup of planar extension
in a Kraynik-Reinelt box to Hencky strain ``--strain`` (``ExtensionalFlowCurve``: the steady
window after the transient, ``VertexModel.steady_state``), for ``--seeds`` tilings; the
continuum model takes the parameters of ``--fit`` (default the finite-size study's 256-cell
shear fit).  Prints ``S_xx - S_yy`` (the seed mean with its standard error) and the shape
index ``p`` for both, and plots them against ``e`` (``--plot``).

Usage::

    python benchmarks/vertex_extensional_flow_curve.py      # 64 cells, 3 p0, 5 rates, 3 seeds
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

FIT = Path(__file__).resolve().parents[1] / "docs/paper/finite_size/n256_energy_rkc/parameters.json"
CONTINUUM = ("p0_star", "alpha", "beta", "tau_p", "C")


def main() -> None:
    import matplotlib.pyplot as plt

    import rheoframe as rf
    from rheoframe.models.vertex import VertexModel

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fit", type=Path, default=FIT, help="parameters.json of a fit")
    parser.add_argument("--cells", type=int, default=64)
    parser.add_argument("--p0", type=float, nargs="+", default=[3.7, 3.8, 3.9])
    parser.add_argument("--rates", type=float, nargs="+",
                        default=[1e-3, 3e-3, 1e-2, 3e-2, 1e-1])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--strain", type=float, default=5.0, help="Hencky strain (default 5)")
    parser.add_argument("--n", type=int, default=101)
    parser.add_argument("--plot", type=Path, default=Path("vertex_extensional_flow_curve.png"))
    args = parser.parse_args()
    fitted = {k: v["value"] for k, v in json.loads(args.fit.read_text())["parameters"].items()}
    print("fitted in shear:", ", ".join(f"{k} = {fitted[k]:.4g}" for k in fitted))
    rates = np.asarray(args.rates, dtype=float)
    curve = rf.protocols.ExtensionalFlowCurve(rates,
                                              options={"strain": args.strain, "n": args.n})
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    print(f"{'p0':>5} {'rate':>7} {'Sxx-Syy vertex':>18} {'cont.':>7} {'p vertex':>18} "
          f"{'cont.':>7}")
    start = time.perf_counter()
    for k, p0 in enumerate(args.p0):
        runs = [curve.run(VertexModel(p0, n_cells=args.cells, seed=seed))
                for seed in range(args.seeds)]
        n1 = np.array([r.stress[:, 0, 0] - r.stress[:, 1, 1] for r in runs])
        p = np.array([r["perimeter"] for r in runs])
        model = rf.models.TissueModel(p0=p0, **{c: fitted[c] for c in CONTINUUM})
        cont = rf.protocols.ExtensionalFlowCurve(rates).run(model)
        cn1 = cont.stress[:, 0, 0] - cont.stress[:, 1, 1]
        cp = cont["perimeter"]

        def mean_err(a):
            return a.mean(axis=0), a.std(axis=0, ddof=1) / np.sqrt(a.shape[0])

        (m1, e1), (mp, ep) = mean_err(n1), mean_err(p)
        for i, rate in enumerate(rates):
            print(f"{p0:>5.2f} {rate:>7.0e} {m1[i]:>10.4f} +/- {e1[i]:.3f} {cn1[i]:>7.4f} "
                  f"{mp[i]:>10.4f} +/- {ep[i]:.3f} {cp[i]:>7.4f}", flush=True)
        for ax, (m, e, c) in zip(axes, ((m1, e1, cn1), (mp, ep, cp)), strict=True):
            ax.errorbar(rates, m, yerr=e, color=f"C{k}", marker="o", ls="-",
                        label=f"vertex p0 = {p0:g}")
            ax.plot(rates, c, color=f"C{k}", ls="--", label=f"continuum p0 = {p0:g}")
    for ax, label in zip(axes, ("steady S_xx - S_yy", "steady shape index p"), strict=True):
        ax.set(xscale="log", xlabel="extension rate e", ylabel=label)
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=7)
    print(f"(vertex: {args.cells} cells, seeds 0-{args.seeds - 1}, Hencky strain "
          f"{args.strain:g}; {time.perf_counter() - start:.0f} s wall on the machine this ran "
          f"on, a loaded machine runs slower)")
    fig.savefig(args.plot, dpi=110)
    print(f"saved {args.plot}")


if __name__ == "__main__":
    main()
