"""Where each compiled method is fastest: time against error for RODAS4, RODAS5, RODAS5P
and Radau IIA (RADAU5) on tissue startups and an oscillation, through the public API.

Run from the repository root::

    .venv/bin/python benchmarks/solver_crossovers.py [--repeats 3] [--plot PATH]

Cases (:class:`~rheoframe.models.TissueModel`): shear startups to strain 10 with 2001
outputs at ``gd = 1e-3, p0 = 3.6`` and ``gd = 1e-6, p0 = 4.0``
(``Startup(...).run(model, solver=...)``), and large-amplitude oscillation from rest,
``g0 = 1, w = 1, p0 = 3.7``, 20 cycles with 100 outputs a cycle
(``model.respond(Flow.oscillatory_shear(1, 1), times, solver=...)``, which lands on the
kinks of ``|gd|``).  Error: startups, the largest relative shear-stress error where
``|S_ref| > 1e-8``; oscillation, the largest error relative to the stress amplitude.  The
reference is ``rf.Scipy("Radau", rtol=1e-13, atol=1e-20)``; the table states how far it is
from a second, independent one (compiled RODAS5P at ``rtol = 1e-13``), the floor below
which errors mean nothing.  Work: as ``benchmarks/rosenbrock_methods.py`` (median over
``--repeats`` interleaved rounds, the methods in a random order each round, of the median
of up to 20 ms of individually timed warm calls); each method's time and steps at the
errors 1e-5, 1e-7, 1e-9, 1e-11 are interpolated log-log on its ``rtol`` sweep (1e-4 ..
1e-13, ``atol = 1e-14``), and so is the ``rtol`` that reaches that error.  Prints markdown
tables; saves the work-precision plot.
"""

from __future__ import annotations

import argparse
import random
from pathlib import Path

import matplotlib
import numpy as np
from rosenbrock_methods import _at, _time

import rheoframe as rf
from rheoframe.models import TissueModel

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after selecting the backend)

ROOT = Path(__file__).resolve().parents[1]
ATOL = 1e-14
METHODS = {"RODAS4": lambda r: rf.Rosenbrock("RODAS4", rtol=r, atol=ATOL),
           "RODAS5": lambda r: rf.Rosenbrock("RODAS5", rtol=r, atol=ATOL),
           "RODAS5P": lambda r: rf.Rosenbrock("RODAS5P", rtol=r, atol=ATOL),
           "RADAU5": lambda r: rf.solvers.Radau(rtol=r, atol=ATOL)}
RTOLS = tuple(10.0 ** -k for k in range(4, 14))
ERRORS = (1e-5, 1e-7, 1e-9, 1e-11)


class Case:
    """A run through the public API and its error measure."""

    def __init__(self, name: str, model, run, measure: str):
        self.name, self.model, self._run, self.measure = name, model, run, measure

    def run(self, solver) -> np.ndarray:
        return self._run(self.model, solver).shear_stress

    def error(self, s: np.ndarray, ref: np.ndarray) -> float:
        if self.measure == "pointwise":
            keep = np.abs(ref) > 1e-8
            return float(np.max(np.abs(s[keep] - ref[keep]) / np.abs(ref[keep])))
        return float(np.max(np.abs(s - ref)) / np.max(np.abs(ref)))


def cases() -> list[Case]:
    out = []
    for rate, p0 in ((1e-3, 3.6), (1e-6, 4.0)):
        protocol = rf.protocols.Startup(rate, 10.0, n=2001)
        out.append(Case(f"startup gd = {rate:g}, p0 = {p0:g}", TissueModel(p0=p0),
                        lambda m, s, p=protocol: p.run(m, solver=s), "pointwise"))
    flow = rf.Flow.oscillatory_shear(1.0, 1.0)
    times = np.linspace(0.0, 20 * 2 * np.pi, 2001)
    out.append(Case("oscillation g0 = 1, w = 1, p0 = 3.7, 20 cycles", TissueModel(p0=3.7),
                    lambda m, s: m.respond(flow, times, solver=s), "amplitude"))
    return out


def measure(case: Case, repeats: int) -> dict:
    """Errors, steps, times over the sweep, and the reference floor."""
    reference = case.run(rf.Scipy("Radau", rtol=1e-13, atol=1e-20))
    floor = case.error(case.run(rf.Rosenbrock("RODAS5P", rtol=1e-13, atol=ATOL)), reference)
    runs = {(m, r): make(r) for m, make in METHODS.items() for r in RTOLS}
    errors = {k: case.error(case.run(s), reference) for k, s in runs.items()}
    steps = {k: case._run(case.model, s).info["stats"]["steps"] for k, s in runs.items()}
    rounds: dict = {k: [] for k in runs}
    for _ in range(repeats):
        for r in RTOLS:
            order = list(METHODS)
            random.shuffle(order)
            for m in order:
                rounds[m, r].append(_time(lambda s=runs[m, r]: case.run(s)))
    times = {k: float(np.median(v)) for k, v in rounds.items()}
    return {"errors": errors, "steps": steps, "times": times, "floor": floor}


def interpolated(data: dict, method: str, what: str) -> list[float]:
    errors = [data["errors"][method, r] for r in RTOLS]
    values = {"times": [data["times"][method, r] for r in RTOLS],
              "steps": [data["steps"][method, r] for r in RTOLS], "rtol": list(RTOLS)}[what]
    return [_at(errors, values, e) for e in ERRORS]


def table(name: str, data: dict) -> None:
    print(f"\n{name} (reference floor {data['floor']:.1e})\n")
    print("| method | " + " | ".join(f"error {e:.0e}: ms (steps) [rtol]" for e in ERRORS)
          + " |")
    print("|---|" + "---|" * len(ERRORS))
    for m in METHODS:
        cells = zip(interpolated(data, m, "times"), interpolated(data, m, "steps"),
                    interpolated(data, m, "rtol"), strict=True)
        print(f"| {m} | " + " | ".join("-" if t != t else f"{1e3 * t:.2f} ({n:.0f}) [{r:.0e}]"
                                       for t, n, r in cells) + " |")
    at = {m: interpolated(data, m, "times") for m in METHODS}
    best = [min((at[m][i], m) for m in METHODS if at[m][i] == at[m][i])[1]
            if any(at[m][i] == at[m][i] for m in METHODS) else "-" for i in range(len(ERRORS))]
    print("| fastest | " + " | ".join(best) + " |")


def plot(results: dict, path: Path) -> None:
    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4.2))
    for ax, (name, data) in zip(np.atleast_1d(axes), results.items(), strict=True):
        for m in METHODS:
            ax.loglog([data["errors"][m, r] for r in RTOLS],
                      [1e3 * data["times"][m, r] for r in RTOLS], "o-", ms=3, label=m)
        ax.axvline(data["floor"], color="0.6", ls=":", lw=1, label="reference floor")
        ax.set_xlabel("shear-stress error")
        ax.set_ylabel("time per call (ms)")
        ax.set_title(name, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle("public-API time against error (shared, loaded 2-core machine)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--plot", type=Path, default=ROOT / "docs" / "solver_crossovers.png")
    args = parser.parse_args()
    random.seed(0)
    results = {c.name: measure(c, args.repeats) for c in cases()}
    for name, data in results.items():
        table(name, data)
    plot(results, args.plot)
    print(f"\nwrote {args.plot}")


if __name__ == "__main__":
    main()
