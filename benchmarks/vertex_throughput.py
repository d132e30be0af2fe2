"""Vertex-model throughput: overdamped shear steps per second against system size.

A step is what a production run of ``scheme="paper"`` does every step: areas, perimeters and
forces, the T1 scan (a T1 pass whenever an edge is below ``l_c``), the paper's step
``dt = 0.01 l_min / F_max``, the Lees-Edwards update and wrap.  Each size starts from a seeded
tiling partly relaxed by FIRE and is sheared at ``gd = 1e-3`` (the paper's rate); compilation
is excluded (warm-up run).

Single thread: the default serial kernels.  Two threads: the same kernels compiled with
``parallel=True`` (``RHEOFRAME_VERTEX_PARALLEL=1``, ``NUMBA_NUM_THREADS=2``), run in a
subprocess.  The ratio is to cellGPU's compiled C++ CPU path on this kind of machine
(6044 steps/s at 1024 cells, 1173 at 4096, 188 at 16384).

Usage::

    python benchmarks/vertex_throughput.py            # table + docs/vertex_throughput.png
    python benchmarks/vertex_throughput.py --sizes 256 1024
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CELLGPU = {1024: 6044.0, 4096: 1173.0, 16384: 188.0}
ROOT = Path(__file__).resolve().parents[1]


def measure(n_cells: int, seconds: float) -> dict:
    """Steps/s of overdamped shear at ``n_cells`` (in this process's kernel mode)."""
    from rheoframe.models.vertex.dynamics import advance
    from rheoframe.models.vertex.fire import minimize
    from rheoframe.models.vertex.parameters import VertexParameters
    from rheoframe.models.vertex.system import System
    from rheoframe.models.vertex.tiling import random_tiling

    system = System(random_tiling(n_cells, seed=0), VertexParameters(p0=3.8, scheme="paper"))
    minimize(system, ftol=1e-4, max_steps=2000)
    time_reached, steps, _ = advance(system, 0.0, 1e12, 1e-3, max_steps=20)  # warm-up
    trial = 200
    while True:
        start = time.perf_counter()
        time_reached, done, n_t1 = advance(system, time_reached, 1e12, 1e-3, max_steps=trial)
        wall = time.perf_counter() - start
        if wall > seconds:
            return {"n_cells": n_cells, "steps_per_s": done / wall, "steps": done, "t1": n_t1}
        trial = int(trial * max(2.0, 1.2 * seconds / max(wall, 1e-6)))


def worker(sizes: list[int], seconds: float) -> None:
    for n in sizes:
        print(json.dumps(measure(n, seconds)), flush=True)


def run_mode(sizes: list[int], seconds: float, threads: int) -> dict[int, float]:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), PYTHONWARNINGS="ignore")
    if threads > 1:
        env["RHEOFRAME_VERTEX_PARALLEL"] = "1"
    cmd = [sys.executable, __file__, "--worker", "--seconds", str(seconds), "--sizes"]
    out = subprocess.run(
        cmd + [str(n) for n in sizes], env=env, check=True, capture_output=True, text=True
    ).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    return {r["n_cells"]: r["steps_per_s"] for r in rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 1024, 4096, 16384])
    parser.add_argument("--seconds", type=float, default=2.0, help="timing per measurement")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--plot", default=str(ROOT / "docs" / "vertex_throughput.png"))
    args = parser.parse_args()
    if args.worker:
        worker(args.sizes, args.seconds)
        return
    load_before = os.getloadavg()[0]
    one = run_mode(args.sizes, args.seconds, 1)
    two = run_mode(args.sizes, args.seconds, 2)
    # other processes on the machine distort the 2-thread figure most: report the load
    print(f"1-min load average: {load_before:.2f} before, {os.getloadavg()[0]:.2f} after")
    print(f"{'N_c':>6} {'1 thread':>10} {'2 threads':>10} {'cellGPU':>8} {'ratio 1t':>8}")
    for n in args.sizes:
        ref = CELLGPU.get(n)
        ratio = f"{one[n] / ref:8.2f}" if ref else f"{'-':>8}"
        ref_s = f"{ref:8.0f}" if ref else f"{'-':>8}"
        print(f"{n:>6} {one[n]:>10.0f} {two[n]:>10.0f} {ref_s} {ratio}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.loglog(args.sizes, [one[n] for n in args.sizes], "o-", label="rheoframe, 1 thread")
    ax.loglog(args.sizes, [two[n] for n in args.sizes], "s-", label="rheoframe, 2 threads")
    ax.loglog(list(CELLGPU), list(CELLGPU.values()), "k^--", label="cellGPU C++ CPU")
    ax.set_xlabel("number of cells $N_c$")
    ax.set_ylabel("steps / s")
    ax.legend()
    fig.tight_layout()
    Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.plot, dpi=120)
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
