"""Auto's choice on flows with kinks: DOP853 (switching to RODAS5 where it finds the problem
stiff) against RODAS5, through the public API, on oscillations of the tissue model.

Run from the repository root::

    RHEOFRAME_CACHE_DIR=/tmp/rfcache python benchmarks/oscillation_choice.py

Each case: 20 cycles from rest, 2001 outputs, the default ``rtol = 1e-7``; error: the
largest shear-stress error relative to the stress amplitude against RODAS5P at
``rtol = 1e-12``; time: the fastest of ``--repeats`` calls (the two solvers take turns).
Prints a markdown table: steps (Jacobians), error and milliseconds of each, and the time
ratio RODAS5 / Auto (> 1: Auto faster).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import rheoframe as rf

#: (p0, tau_p, gamma0, w): the peers' case, then stiffer and less stiff neighbours.
CASES = ((3.7, 0.1, 1.0, 1.0), (3.5, 0.1, 1.0, 1.0), (4.0, 0.1, 1.0, 1.0),
         (3.7, 0.1, 0.01, 1.0), (3.7, 0.5, 1.0, 1.0), (3.7, 0.03, 1.0, 1.0),
         (3.7, 0.01, 1.0, 1.0), (3.7, 1e-4, 1.0, 1.0), (3.7, 0.1, 1.0, 0.1),
         (3.7, 0.1, 1.0, 0.01), (3.7, 0.1, 10.0, 1.0))


def fastest_ms(call, repeats: int) -> float:
    """The fastest of ``repeats`` timed calls, in ms."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return 1e3 * best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print("| p0 | tau_p | gamma0 | w | Auto: steps (Jacobians), error, ms "
          "| RODAS5: steps (Jacobians), error, ms | RODAS5 / Auto |")
    print("|---|---|---|---|---|---|---|")
    for p0, tau_p, g0, w in CASES:
        model = rf.models.TissueModel(p0=p0, tau_p=tau_p)
        flow = rf.Flow.oscillatory_shear(g0, w)
        times = np.linspace(0.0, 20 * 2 * np.pi / w, 2001)
        ref = model.respond(flow, times, solver=rf.Rosenbrock("RODAS5P", rtol=1e-12,
                                                              atol=1e-16)).shear_stress
        cells, ms = [], []
        for solver in (rf.Auto(), rf.Rosenbrock()):
            r = model.respond(flow, times, solver=solver)
            error = np.abs(r.shear_stress - ref).max() / np.abs(ref).max()
            ms.append(fastest_ms(lambda s=solver, m=model, f=flow, t=times:
                                 m.respond(f, t, solver=s), args.repeats))
            stats = r.info["stats"]
            cells.append(f"{stats['steps']} ({stats['jacobian_evaluations']}), "
                         f"{error:.1e}, {ms[-1]:.2f}")
        print(f"| {p0:g} | {tau_p:g} | {g0:g} | {w:g} | {cells[0]} | {cells[1]} "
              f"| {ms[1] / ms[0]:.2f} |")


if __name__ == "__main__":
    main()
