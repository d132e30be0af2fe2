"""What holds each ``rkc`` step in the flowing state: the edge caps or the error control.

A startup at ``p0 = 3.8`` (seed ``--seed``) is run to strain ``--start`` at ``gd = --rate``,
then stepped one accepted step at a time over ``--window`` time units, for each
``position_tol`` in ``--tols``.  Per step: its size, the step its controller proposed, the
largest step the edge caps allow at its start (no edge shrinks by more than
``move_fraction`` of its length, no edge longer than ``l_c`` passes below it: the T1
landing), its T1s, rejections, force evaluations (those of the power iterations apart) and
the spectral-radius estimate ``rho`` (times the controller's 1.2 safety factor, as
the stage count uses it).  Prints, per tolerance: steps, the mean and median
step, the share held by a cap (the step equals the cap and the cap is below the proposal),
the force evaluations and the power iterations' share, the median ``rho`` and stage count,
and the median step 1..8 steps after a T1.

Stepping from Python adds one force evaluation per step (the driver's start), which is
not counted.  Usage::

    python benchmarks/vertex_step_limits.py --cells 1024 --tols 1e-3 1e-2 1e-1
"""

from __future__ import annotations

import argparse

import numpy as np


def profile(n_cells: int, seed: int, rate: float, start: float, window: float,
            tol: float) -> dict:  # fmt: skip
    """Step-by-step record of one window of the flowing state."""
    from rheoframe.models.vertex import VertexModel
    from rheoframe.models.vertex.dynamics import advance
    from rheoframe.models.vertex.geometry import step_cap
    from rheoframe.models.vertex.rkc import rkc_stages
    from rheoframe.models.vertex.run import run_shear

    system = VertexModel(3.8, n_cells=n_cells, seed=seed, scheme="rkc",
                         position_tol=tol).system()  # fmt: skip
    run_shear(system, rate, np.array([0.0, start / rate]), {})
    p, time = system.parameters, start / rate
    rows = []
    while time < start / rate + window:
        system.compute()
        t = system.tissue
        cap = step_cap(system.mesh, t.lattice, t.strain, system.work.force, 1.0 / p.zeta,
                       rate, p.move_fraction, p.l_c)  # fmt: skip
        proposal, before = system.dt_next, system.work.counters.copy()
        reached, _, n_t1 = advance(system, time, start / rate + window, rate, max_steps=1)
        d = system.work.counters - before
        rows.append((reached - time, proposal, cap, n_t1, d[1], d[2] - 1, d[5], system.rho))
        time = reached
    h, proposal, cap, n_t1, rejected, evals, spectral, rho = np.array(rows).T
    after = np.flatnonzero(n_t1 > 0)
    return {
        "steps": h.size, "mean": h.mean(), "median": np.median(h), "t1": int(n_t1.sum()),
        "rejected": int(rejected.sum()),
        "capped": float(np.mean(np.isclose(h, cap, rtol=1e-9) & (cap < proposal))),
        "evals": int(evals.sum()), "spectral": float(spectral.sum() / evals.sum()),
        "rho": float(np.median(rho)),
        "stages": float(np.median([rkc_stages(x, r) for x, r in zip(h, rho, strict=True)])),
        "after_t1": [float(np.median(h[np.minimum(after + k, h.size - 1)]))
                     for k in range(1, 9)],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=float, default=1e-3)
    parser.add_argument("--start", type=float, default=1.0, help="strain the window starts at")
    parser.add_argument("--window", type=float, default=100.0, help="time units")
    parser.add_argument("--tols", type=float, nargs="+", default=[1e-3, 1e-2, 1e-1])
    args = parser.parse_args()
    print(f"{args.cells} cells, p0 = 3.8, seed {args.seed}, gd = {args.rate:g}, "
          f"t = {args.start / args.rate:g} .. +{args.window:g}")
    print(f"{'tol':>7} {'steps':>6} {'mean h':>7} {'median':>7} {'T1s':>4} {'rej':>4} "
          f"{'capped':>7} {'evals':>6} {'spec':>5} {'rho':>6} {'s':>3}  median h 1..8 after a T1")
    for tol in args.tols:
        r = profile(args.cells, args.seed, args.rate, args.start, args.window, tol)
        print(f"{tol:>7.0e} {r['steps']:>6} {r['mean']:>7.3f} {r['median']:>7.3f} {r['t1']:>4} "
              f"{r['rejected']:>4} {100 * r['capped']:>6.1f}% {r['evals']:>6} "
              f"{100 * r['spectral']:>4.1f}% {r['rho']:>6.1f} {r['stages']:>3.0f}  "
              + " ".join(f"{x:.3f}" for x in r["after_t1"]), flush=True)


if __name__ == "__main__":
    main()
