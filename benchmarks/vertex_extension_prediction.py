"""The continuum tissue model fitted in shear, predicting planar extension of the vertex model.

The continuum model takes the parameters fitted to vertex-model shear startups and flow curves
(``--fit``, default the finite-size study's 256-cell fit) with no refit; the vertex model runs
startups of planar extension in a Kraynik-Reinelt box at the same ``p0`` values and rates.
Both are compared on ``S_xx - S_yy``, the shape index ``p`` and the orientation difference
(the vertex model's ``Q_xx - Q_yy`` against ``orientation_scale (sigma_xx - sigma_yy)``,
the fit's own conversion of units).  Prints a table of the means over the second half of the
run (the vertex values with the standard error of the window mean, samples taken as
independent) and saves the startup curves (``--plot``).  As a control, the same two models
in simple shear at the same invariant rate ``gd = 2 e`` (strain 10): the shear stress the
fit was made to describe, here at ``--cells`` cells.

Usage::

    python benchmarks/vertex_extension_prediction.py        # 64 cells, 3 p0, 2 rates: minutes
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

FIT = Path(__file__).resolve().parents[1] / "docs/paper/finite_size/n256_energy_rkc/parameters.json"
CONTINUUM = ("p0_star", "alpha", "beta", "tau_p", "C")


def observables(response, scale: float) -> dict:
    """``S_xx - S_yy``, ``p`` and the orientation difference (times ``scale``), per output."""
    s, o = response.stress, response["orientation"]
    return {"n1": s[:, 0, 0] - s[:, 1, 1], "p": response["perimeter"],
            "q": scale * (o[:, 0, 0] - o[:, 1, 1])}  # fmt: skip


def main() -> None:
    import rheoframe as rf
    from rheoframe.models.vertex import VertexModel

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fit", type=Path, default=FIT, help="parameters.json of a fit")
    parser.add_argument("--cells", type=int, default=64)
    parser.add_argument("--p0", type=float, nargs="+", default=[3.7, 3.8, 3.9])
    parser.add_argument("--rates", type=float, nargs="+", default=[1e-2, 1e-3])
    parser.add_argument("--strain", type=float, default=5.0, help="Hencky strain (default 5)")
    parser.add_argument("--n", type=int, default=51)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plot", type=Path, default=Path("vertex_extension_prediction.png"))
    args = parser.parse_args()
    fitted = {k: v["value"] for k, v in json.loads(args.fit.read_text())["parameters"].items()}
    print("fitted in shear:", ", ".join(f"{k} = {fitted[k]:.4g}" for k in fitted))
    print(f"{'p0':>5} {'rate':>7} {'Sxx-Syy vertex':>16} {'cont.':>7} {'p vertex':>16} "
          f"{'cont.':>7} {'dQ vertex':>16} {'cont.':>7} {'Sxy(2e) vertex':>16} {'cont.':>7} "
          f"{'wall s':>7}")  # fmt: skip
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(args.rates), 3, figsize=(12, 3.3 * len(args.rates)),
                             squeeze=False, constrained_layout=True)  # fmt: skip
    half = slice(args.n // 2, None)
    for row, rate in enumerate(args.rates):
        for k, p0 in enumerate(args.p0):
            protocol = rf.protocols.PlanarExtension(rate=rate, strain=args.strain, n=args.n)
            start = time.perf_counter()
            vertex = observables(protocol.run(VertexModel(p0, n_cells=args.cells,
                                                          seed=args.seed)), 1.0)  # fmt: skip
            wall = time.perf_counter() - start
            model = rf.models.TissueModel(p0=p0, **{c: fitted[c] for c in CONTINUUM})
            continuum = observables(protocol.run(model), fitted["orientation_scale"])
            shear = rf.protocols.Startup(rate=2 * rate, strain=10.0, n=args.n)
            vertex["sxy"] = shear.run(VertexModel(p0, n_cells=args.cells,
                                                  seed=args.seed)).shear_stress  # fmt: skip
            continuum["sxy"] = shear.run(model).shear_stress
            cells = []
            for name in ("n1", "p", "q", "sxy"):
                w = vertex[name][half]
                cells += [f"{w.mean():8.4f} +/- {w.std(ddof=1) / np.sqrt(w.size):.3f}",
                          f"{continuum[name][half].mean():7.4f}"]  # fmt: skip
            print(f"{p0:>5.2f} {rate:>7.0e} " + " ".join(
                f"{c:>16}" if i % 2 == 0 else f"{c:>7}" for i, c in enumerate(cells))
                + f" {wall:>7.1f}", flush=True)  # fmt: skip
            hencky = np.linspace(0.0, args.strain, args.n)
            for ax, name in zip(axes[row], ("n1", "p", "q"), strict=True):
                ax.plot(hencky, vertex[name], color=f"C{k}", label=f"vertex p0 = {p0:g}")
                ax.plot(hencky, continuum[name], color=f"C{k}", ls="--",
                        label=f"continuum p0 = {p0:g}")  # fmt: skip
        for ax, label in zip(axes[row], ("S_xx - S_yy", "shape index p",
                                         "Q_xx - Q_yy (vertex units)"), strict=True):  # fmt: skip
            ax.set(xlabel="Hencky strain", ylabel=label, title=f"rate {rate:g}")
    axes[0, 0].legend(fontsize=7)
    print(f"(vertex: {args.cells} cells, seed {args.seed}; wall seconds of the vertex extension "
          f"run on the machine this ran on, a loaded machine runs slower)")
    fig.savefig(args.plot, dpi=110)
    print(f"saved {args.plot}")


if __name__ == "__main__":
    main()
