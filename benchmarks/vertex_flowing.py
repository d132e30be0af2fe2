"""Cost and accuracy of the vertex time steppers in the flowing state of a startup.

Startups at ``p0 = 3.8`` from the seeded rest states, to strain ``--strain``; the flowing
state is the strain interval ``[--flowing, --strain]``.  Per scheme and rate: the CPU
seconds of the flowing state (between the outputs at its two ends, per seed), the steps and
force evaluations of the whole run, and the seed-averaged flowing-state shear stress,
perimeter, orientation and T1 rate per cell per unit strain with their standard errors
(``--seeds`` seeds).  A scheme may carry its ``position_tol`` after an ``@``
(``rkc@1e-2``).  Force evaluations are the machine-independent cost (``evals``, whole run;
``/step`` per accepted step; ``spec %`` the share of the ``rkc`` power iterations).  A
scheme agrees with the reference ``paper`` (or the first scheme listed) when every
observable differs by less than the two schemes' standard errors combined (``ok``; ``-``
with one seed).  Prints a table and saves a plot (``--plot``).

Usage::

    python benchmarks/vertex_flowing.py                       # 64 cells, gd = 1e-3: minutes
    python benchmarks/vertex_flowing.py --cells 1024 --rates 1e-3 1e-4 --seeds 0 \\
        --schemes rkc multirate                               # the 1024-cell cost
    python benchmarks/vertex_flowing.py --cells 256 --schemes rkc rkc@3e-3 rkc@1e-2
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

OBSERVABLES = ("stress", "perimeter", "orientation", "t1_rate")


def run(scheme: str, n_cells: int, seed: int, rate: float, strain: float, flowing: float,
        outputs: int) -> dict:  # fmt: skip
    """One startup: flowing-state means and costs."""
    from rheoframe.flow import Flow
    from rheoframe.models.vertex import VertexModel

    name, _, tol = scheme.partition("@")
    model = VertexModel(3.8, n_cells=n_cells, seed=seed, scheme=name,
                        position_tol=float(tol) if tol else None)
    model.rest_state()
    strains = np.linspace(0.0, strain, outputs + 1)
    clock: dict[int, float] = {}
    response = model.respond(Flow.simple_shear(rate), strains / rate,
                             callback=lambda i, _: clock.setdefault(i, time.process_time()))
    late = strains >= flowing - 1e-12
    first, last = np.flatnonzero(late)[[0, -1]]
    t1 = response["t1_count"]
    return {
        "cpu": clock[last] - clock[first],
        "steps": response.info["steps"],
        "evals": response.info["force_evaluations"],
        "spectral": response.info["spectral_evaluations"],
        "t1": int(t1[-1]),
        "stress": float(np.mean(response.shear_stress[late])),
        "perimeter": float(np.mean(response["perimeter"][late])),
        "orientation": float(np.mean(response["orientation"][late])),
        "t1_rate": float((t1[last] - t1[first]) / (n_cells * (strains[last] - strains[first]))),
    }


def _stats(rows: list[dict], key: str) -> tuple[float, float]:
    values = np.array([r[key] for r in rows])
    se = values.std(ddof=1) / np.sqrt(len(values)) if len(values) > 1 else np.nan
    return float(values.mean()), float(se)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=64)
    parser.add_argument("--rates", type=float, nargs="+", default=[1e-3])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--schemes", nargs="+", default=["paper", "rkc", "multirate"])
    parser.add_argument("--strain", type=float, default=2.0)
    parser.add_argument("--flowing", type=float, default=1.0)
    parser.add_argument("--outputs", type=int, default=40)
    parser.add_argument("--plot", default="docs/vertex_flowing.png")
    args = parser.parse_args()

    print(f"{args.cells} cells, p0 = 3.8, strain {args.strain:g} (flowing from "
          f"{args.flowing:g}), seeds {args.seeds}; CPU seconds of the flowing state per seed")
    head = (f"{'gd':>7} {'scheme':>10} {'cpu s':>8} {'x':>5} {'steps':>7} {'evals':>8} "
            f"{'/step':>5} {'spec %':>6} "
            + " ".join(f"{name:>17}" for name in OBSERVABLES) + "  ok")
    print(head)
    table = {}
    for rate in args.rates:
        for scheme in args.schemes:
            rows = [run(scheme, args.cells, seed, rate, args.strain, args.flowing, args.outputs)
                    for seed in args.seeds]  # fmt: skip
            table[rate, scheme] = rows
            base = table[rate, args.schemes[0]]
            cpu = np.mean([r["cpu"] for r in rows])
            speed = np.mean([r["cpu"] for r in base]) / cpu
            cells, ok = [], len(args.seeds) > 1 or None
            for name in OBSERVABLES:
                mean, se = _stats(rows, name)
                ref, ref_se = _stats(base, name)
                if ok is not None and scheme != args.schemes[0]:
                    ok &= bool(abs(mean - ref) <= np.hypot(se, ref_se))
                cells.append(f"{mean:>9.4g}+-{se:<6.2g}")
            steps = int(np.mean([r["steps"] for r in rows]))
            evals = int(np.mean([r["evals"] for r in rows]))
            spectral = 100 * np.sum([r["spectral"] for r in rows]) / np.sum(
                [r["evals"] for r in rows])
            verdict = "-" if ok is None else "yes" if ok else "NO"
            print(f"{rate:>7.0e} {scheme:>10} {cpu:>8.2f} {speed:>5.2f} {steps:>7} {evals:>8} "
                  f"{evals / steps:>5.1f} {spectral:>6.1f} "
                  + " ".join(cells) + f"  {verdict}", flush=True)
    _plot(table, args)


def _plot(table: dict, args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 1 + len(OBSERVABLES), figsize=(3.2 * (1 + len(OBSERVABLES)), 3))
    for k, scheme in enumerate(args.schemes):
        for j, rate in enumerate(args.rates):
            rows = table[rate, scheme]
            x = j + 0.8 * (k - (len(args.schemes) - 1) / 2) / len(args.schemes)
            label = scheme if j == 0 else None
            axes[0].bar(x, np.mean([r["cpu"] for r in rows]), width=0.8 / len(args.schemes),
                        color=f"C{k}", label=label)  # fmt: skip
            for ax, name in zip(axes[1:], OBSERVABLES, strict=True):
                mean, se = _stats(rows, name)
                ax.errorbar(x, mean, yerr=se, fmt="o", color=f"C{k}", capsize=3)
    for ax, name in zip(axes, ("CPU s (flowing)", *OBSERVABLES), strict=True):
        ax.set_xticks(range(len(args.rates)), [f"{r:g}" for r in args.rates])
        ax.set_xlabel("shear rate")
        ax.set_title(name)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{args.cells} cells, p0 = 3.8, seeds {args.seeds}", fontsize=9)
    fig.tight_layout()
    Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.plot, dpi=110)
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
