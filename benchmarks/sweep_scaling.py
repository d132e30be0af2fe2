"""Sweep scaling and the cost of the paper-scale specs.

1. **Scaling**: an 8-task vertex sweep (startup, N_c = 64 by default) run by
   ``rheoframe.sweep`` on a local cluster of 1 and then 2 single-threaded workers.  The
   cluster is started and its workers warmed (imports, compiled-kernel cache) before the
   clock starts, so the time is the sweep's own; the end-to-end time with the cluster start
   is printed too.  Target: speed-up >= 1.7 on 2 cores.
2. **Cost**: integrator steps per unit strain (counted over a strain window past the elastic
   loading) and throughput of ``VertexModel`` at two small sizes for every rate of
   ``docs/specs/*.toml``, extrapolated to N_c = 4096 (steps per unit strain by the power law
   through the two sizes; steps per second as cost per step proportional to N_c), giving the
   CPU-hours of each shipped spec.

Prints tables and saves ``docs/sweep_scaling.png``.  Usage::

    python benchmarks/sweep_scaling.py                 # both parts (a few minutes)
    python benchmarks/sweep_scaling.py --only scaling --cells 64 --strain 1.0
    python benchmarks/sweep_scaling.py --only cost --sizes 256 1024
"""

from __future__ import annotations

import argparse
import logging
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _warm(n_cells: int) -> None:
    import rheoframe as rf
    from rheoframe.models.vertex import VertexModel

    rf.protocols.Startup(rate=1e-2, strain=0.01, n=2).run(VertexModel(p0=3.8, n_cells=n_cells))


def scaling(cells: int, strain: float, rate: float, tasks: int) -> dict[int, tuple[float, float]]:
    """Wall seconds (sweep only, end to end) of a ``tasks``-task sweep on 1 and 2 workers."""
    from distributed import Client, LocalCluster

    import rheoframe.sweep as rs

    p0 = [round(3.6 + 0.05 * i, 2) for i in range(tasks)]
    sweep = rs.Sweep("VertexModel", grid={"p0": p0}, settings={"n_cells": cells},
                     protocol={"name": "Startup", "rate": rate, "strain": strain, "n": 21})
    _warm(cells)
    times = {}
    for workers in (1, 2):
        start = time.perf_counter()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None,
                          silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
            client.run(_warm, cells)
            root = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
            try:
                t0 = time.perf_counter()
                store = sweep.run(root / "store", scheduler=cluster.scheduler_address,
                                  progress=False)
                wall = time.perf_counter() - t0
                assert store.status()["done"] == tasks
            finally:
                shutil.rmtree(root)
        times[workers] = (wall, time.perf_counter() - start)
        print(f"  {workers} worker(s): sweep {wall:7.2f} s, with cluster start "
              f"{times[workers][1]:7.2f} s", flush=True)
    return times


def _spec_rates() -> dict[str, tuple[list[float], float, int]]:
    """Each shipped spec: (rates, strain per run, runs per rate)."""
    import rheoframe.sweep as rs

    out = {}
    for path in sorted((ROOT / "docs" / "specs").glob("*.toml")):
        sweep = rs.Sweep.from_file(path)
        tasks = len(sweep.tasks())
        protocol = sweep.protocol
        if protocol["name"] == "Startup":
            out[path.name] = ([protocol["rate"]], protocol["strain"], tasks)
        else:
            options = protocol.get("options", {})
            out[path.name] = (list(protocol["rates"]), options.get("strain", 10.0), tasks)
    return out


def measure(n_cells: int, rate: float, settle: float, window: float) -> tuple[float, float]:
    """(steps per unit strain, cell-steps per second) of startup at p0 = 3.8.

    Steps per unit strain are counted over the strain window ``[settle, settle + window]``
    (past the elastic loading, where the step is set by the flowing tissue); the throughput
    ``N_c x steps / wall`` over the whole run.
    """
    import rheoframe as rf
    from rheoframe.models.vertex import VertexModel

    model = VertexModel(p0=3.8, n_cells=n_cells, seed=0)
    model.rest_state()
    total = settle + window
    n = int(round(total / window)) + 1
    start = time.perf_counter()
    result = rf.protocols.Startup(rate=rate, strain=total, n=n).run(model)
    wall = time.perf_counter() - start
    steps = result["steps"]
    return (steps[-1] - steps[-2]) / window, n_cells * steps[-1] / wall


def cost(sizes: list[int], settle: float, window: float) -> dict:
    """Measured step counts at ``sizes`` and the extrapolated CPU-hours of each shipped spec.

    Steps per unit strain are extrapolated to N_c = 4096 by the power law through the two
    sizes (per rate); the throughput by cost per step proportional to N_c, from the mean
    cell-steps per second measured at the larger size.
    """
    specs = _spec_rates()
    rates = sorted({r for rs_, _, _ in specs.values() for r in rs_})
    _warm(sizes[0])
    table = {}
    print(f"  {'N_c':>6} {'rate':>8} {'steps/strain':>13} {'cell-steps/s':>13}")
    for rate in rates:
        for n in sizes:
            table[(n, rate)] = measure(n, rate, settle, window)
            print(f"  {n:6d} {rate:8.0e} {table[(n, rate)][0]:13.4g} "
                  f"{table[(n, rate)][1]:13.4g}", flush=True)
    n1, n2 = sizes[0], sizes[-1]
    target = 4096
    throughput = float(np.mean([table[(n2, r)][1] for r in rates]))
    per_second = throughput / target
    seconds = {}
    for rate in rates:
        s1, s2 = table[(n1, rate)][0], table[(n2, rate)][0]
        a = np.log(s2 / s1) / np.log(n2 / n1)
        seconds[rate] = (s2 * (target / n2) ** a, per_second, a)
    print(f"\n  extrapolated to N_c = {target}: steps/strain ~ N_c^a through N_c = {n1}, {n2};"
          f" {throughput:.3g} cell-steps/s (mean at N_c = {n2}) -> {per_second:.4g} steps/s")
    print(f"  {'rate':>8} {'steps/strain':>13} {'a':>6} {'CPU-h per unit strain':>22}")
    for rate, (s_t, r_t, a) in seconds.items():
        print(f"  {rate:8.0e} {s_t:13.4g} {a:6.2f} {s_t / r_t / 3600:22.3g}")
    print()
    totals = {}
    for name, (spec_rates, run_strain, tasks) in specs.items():
        per_task = sum(seconds[r][0] / seconds[r][1] for r in spec_rates) * run_strain / 3600
        totals[name] = (tasks, per_task, per_task * tasks)
        print(f"  {name}: {tasks} tasks x {per_task:.3g} CPU-h = {per_task * tasks:.3g} CPU-h")
    return {"table": table, "extrapolated": seconds, "totals": totals}


def plot(times: dict | None, costs: dict | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    if times:
        workers = sorted(times)
        wall = [times[w][0] for w in workers]
        axes[0].bar([str(w) for w in workers], wall, color="C0", label="measured")
        axes[0].plot([str(w) for w in workers], [wall[0] / w for w in workers], "k--o",
                     label="ideal")
        axes[0].set_xlabel("workers")
        axes[0].set_ylabel("sweep wall time (s)")
        axes[0].set_title(f"8-task sweep: speed-up {wall[0] / wall[-1]:.2f}")
        axes[0].legend()
    if costs:
        sizes = sorted({n for n, _ in costs["table"]})
        for i, (rate, (s_t, _, _)) in enumerate(costs["extrapolated"].items()):
            measured = [costs["table"][(n, rate)][0] for n in sizes]
            axes[1].loglog(sizes, measured, "o", color=f"C{i}", label=f"rate {rate:g}")
            axes[1].loglog([sizes[-1], 4096], [measured[-1], s_t], "--", color=f"C{i}")
        axes[1].set_xlabel("N_c")
        axes[1].set_ylabel("steps per unit strain")
        axes[1].set_title("measured (o), extrapolated (--)")
        axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("scaling", "cost"), default=None)
    parser.add_argument("--cells", type=int, default=64, help="N_c of the scaling sweep")
    parser.add_argument("--strain", type=float, default=2.0, help="strain of each scaling task")
    parser.add_argument("--rate", type=float, default=1e-3, help="rate of the scaling tasks")
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--sizes", type=int, nargs=2, default=[256, 1024],
                        help="the two N_c of the cost measurement")
    parser.add_argument("--settle", type=float, default=1.0,
                        help="strain before the cost-measurement window")
    parser.add_argument("--window", type=float, default=0.2,
                        help="strain window over which steps are counted")
    parser.add_argument("--out", default=str(ROOT / "docs" / "sweep_scaling.png"))
    args = parser.parse_args()
    times = costs = None
    if args.only in (None, "scaling"):
        print(f"scaling: {args.tasks} startup tasks, N_c = {args.cells}, rate {args.rate:g}, "
              f"strain {args.strain:g}")
        times = scaling(args.cells, args.strain, args.rate, args.tasks)
        print(f"  speed-up 1 -> 2 workers: {times[1][0] / times[2][0]:.2f} (sweep), "
              f"{times[1][1] / times[2][1]:.2f} (with cluster start)\n")
    if args.only in (None, "cost"):
        print(f"cost: startup at p0 = 3.8, default scheme, one core; steps counted over "
              f"strain {args.settle:g}..{args.settle + args.window:g}")
        costs = cost(args.sizes, args.settle, args.window)
    plot(times, costs, Path(args.out))
    print(f"saved {args.out}")


if __name__ == "__main__":
    main()
