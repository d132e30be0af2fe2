"""Side-by-side benchmark at equal error: rheoframe's compiled solver against its peers.

Run from the repository root::

    .venv/bin/python benchmarks/peers.py            # full run, writes docs/peers.{md,png}
    .venv/bin/python benchmarks/peers.py --quick    # smoke run, writes to a temp dir

numbalsoda is benchmark-only (not a dependency): ``apt-get install gfortran`` then
``.venv/bin/pip install numbalsoda``.  Without it the numbalsoda rows are left out and the
report says so.

What is compared
----------------
Every solver integrates the *same* derived system of :class:`~rheoframe.models.TissueModel`
(the unknowns ``p - p0``, the orientation components and ``a / rate``, strain as the clock
at constant rate; time as clock and state for oscillation), from the same initial state, to
the same output grid:

* **rheoframe, public API**: the default solver ``rf.Auto(rtol, atol)`` through the call a
  user makes (``Startup(...).run(model, solver=...)``, ``model.respond(flow, times,
  solver=...)``): protocol, validation, binding, kernel and result together.
* **rheoframe, kernel only**: ``rf.Auto`` (DOP853 on flows with kinks, switching to RODAS5
  where DOP853 finds the problem stiff; without kinks RODAS5, or Radau IIA below
  ``rtol = 1e-8``), and the compiled RODAS5, RODAS5P, Radau IIA and DOP853 kernels on their
  own (``Solver.solve`` on the bound system), the whole loop in numba; the analytic
  Jacobian.  DOP853 on the (stiff) startups stops with ``StiffnessError``: reported as a
  failure.
* **scipy** ``solve_ivp`` Radau: Python callbacks to the same compiled right-hand side and
  analytic Jacobian (:class:`rheoframe.Scipy`); two to three orders of magnitude behind
  (scipy's BDF and LSODA were as slow in earlier runs and are left out to save time).
* **numbalsoda** (compiled LSODA, C++ port of the Fortran code): a numba ``cfunc`` calling
  the same compiled right-hand side; LSODA forms its Jacobian by finite differences (the
  library has no Jacobian argument).

In oscillation ``|gd(t)| = gd0 |cos w t|`` has kinks; rheoframe's integrators are told where
(``jumps``, as ``respond`` does) and restart there.  numbalsoda has no such option (LSODA
copes by lowering its order), so it integrates through them, as its users would.

Cases: two shear startups (``gd = 1e-3, p0 = 3.6`` solid; ``gd = 1e-6, p0 = 4.0`` liquid,
strain 0..10, 2001 outputs); large-amplitude oscillation (``gamma0 = 1``, ``w = 1``,
``p0 = 3.7``, five periods from rest, 501 outputs); a flow curve by integration (``p0 = 3.7``,
7 rates ``1e-3 .. 1``, each integrated to strain 100 and the final stress kept).

Error (against ``solve_ivp`` Radau at ``rtol = 1e-13``, ``atol = 1e-20``): startup, the
largest pointwise relative shear-stress error where ``|S_ref| > 1e-8``; oscillation, the
largest error relative to the stress amplitude ``max |S_ref|``; flow curve, the largest
relative error of the steady stresses.  Work: the median wall time of one solve (kernel plus
the stress evaluation; for the flow curve, all its rates), every call timed on its own so
that a call the scheduler preempts counts as one outlier, not as a slower batch.  Each
solver sweeps ``rtol = 1e-4 .. 1e-12`` at ``atol = 1e-14``; the reference is scipy Radau at
``rtol = 1e-13``.

Fair timing on a shared machine: every repetition runs every configuration of a case back
to back (a fast one a few times, ~20 ms' worth), in a fresh seeded random order, and the
reported time is the median over all repetitions, so load that comes and goes hits all
solvers alike.  Equal error: a peer's time
is interpolated on its log-log work-precision curve at rheoframe's error.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
import numba
import numpy as np
import scipy

import rheoframe as rf
from rheoframe.solving.bind import bind

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after selecting the backend)

try:
    import numbalsoda
except ImportError:                 # benchmark-only; the report says it was not run
    numbalsoda = None

ROOT = Path(__file__).resolve().parents[1]
ATOL = 1e-14
STRESS_FLOOR = 1e-8
REFERENCE = rf.Scipy("Radau", rtol=1e-13, atol=1e-20)
DEFAULT_RTOL = rf.solvers.DEFAULT.rtol
#: The default solver through the public API first (the row the others are compared with).
FAMILIES = ("API", "Auto", "RODAS5", "RODAS5P", "RADAU5", "DOP853", "numbalsoda", "Radau")
STYLE = {"API": ("#000000", "*"), "Auto": ("#d62728", "o"), "RODAS5": ("#ff7f0e", "s"),
         "RODAS5P": ("#e377c2", "x"), "RADAU5": ("#17becf", "v"), "DOP853": ("#8c564b", "P"),
         "numbalsoda": ("#1f77b4", "D"), "Radau": ("#2ca02c", "^")}
LABEL = {"API": "public API (Auto)", "Auto": "Auto kernel", "RODAS5": "RODAS5 kernel",
         "RODAS5P": "RODAS5P kernel", "RADAU5": "Radau IIA kernel", "DOP853": "DOP853 kernel",
         "numbalsoda": "numbalsoda LSODA", "Radau": "scipy Radau"}


@dataclass
class Problem:
    """One integration: the compiled system, its parameters, start and output clock."""

    system: object
    c: np.ndarray
    y0: np.ndarray
    clock: np.ndarray
    jumps: np.ndarray               # kinks of the right-hand side (zeros of cos w t)


@dataclass
class Case:
    """A benchmark case: one or more problems and how their stress error is measured."""

    name: str
    problems: list
    measure: str                    # "pointwise", "amplitude" or "final"
    public: object = None           # solver -> shear stress per problem, by the public API
    reference: list = field(default_factory=list)


def problem(model, flow, times) -> Problem:
    """The system rheoframe would integrate for ``model`` under ``flow`` at ``times``."""
    bound = bind(model, flow, time=times[0])
    system = bound.system
    clock = times * flow.rate if system.clock == "strain" else np.asarray(times, float)
    return Problem(system, bound.constants, bound.y0, clock, flow.kinks(times[0], times[-1]))


def cases(quick: bool) -> list[Case]:
    """The startup, oscillatory and flow-curve cases."""
    n = 201 if quick else 2001
    out = []
    for rate, p0 in ((1e-3, 3.6), (1e-6, 4.0)):
        times = np.linspace(0.0, 10.0 / rate, n)
        model, startup = rf.models.TissueModel(p0=p0), rf.protocols.Startup(rate, 10.0, n=n)
        out.append(Case(f"startup gd = {rate:g}, p0 = {p0:g}",
                        [problem(model, rf.Flow.simple_shear(rate), times)], "pointwise",
                        lambda s, m=model, p=startup: [p.run(m, solver=s).shear_stress]))
    periods = 20 if not quick else 2
    times = np.linspace(0.0, periods * 2 * np.pi, 100 * periods + 1)
    model, flow = rf.models.TissueModel(p0=3.7), rf.Flow.oscillatory_shear(1.0, 1.0)
    out.append(Case(f"oscillation g0 = 1, w = 1, p0 = 3.7, {periods} cycles from rest",
                    [problem(model, flow, times)], "amplitude",
                    lambda s, m=model, f=flow: [m.respond(f, times, solver=s).shear_stress]))
    rates = np.logspace(-3, 0, 3 if quick else 7)
    model = rf.models.TissueModel(p0=3.7)
    out.append(Case(f"flow curve p0 = 3.7, {rates.size} rates",
                    [problem(model, rf.Flow.simple_shear(r),
                             np.array([0.0, 100.0 / r])) for r in rates], "final",
                    lambda s, m=model: [m.respond(rf.Flow.simple_shear(r),
                                                  np.array([0.0, 100.0 / r]),
                                                  solver=s).shear_stress for r in rates]))
    return out


def shear_stress(prob: Problem, Y: np.ndarray) -> np.ndarray:
    """Shear stress at the outputs from the unknowns ``Y`` (n, m)."""
    stress = np.empty((Y.shape[0], 2, 2))
    prob.system.stress_history(np.ascontiguousarray(Y), prob.c, stress)
    return stress[:, 0, 1]


def lsoda_function(system, m: int, nc: int):
    """A numbalsoda right-hand side calling the compiled ``system.rhs``."""
    rhs = system.rhs

    @numba.cfunc(numbalsoda.lsoda_sig)
    def f(t, u, du, p):               # noqa: ARG001 (autonomous: time is a state if needed)
        rhs(numba.carray(u, (m,)), numba.carray(p, (nc,)), numba.carray(du, (m,)))

    return f


class Solve:
    """One solver configuration: ``solve(problem) -> shear stress`` at the outputs."""

    def __init__(self, family: str, rtol: float, pointers: dict, case: Case):
        self.family, self.rtol, self.pointers, self.case = family, rtol, pointers, case
        self.stats: list | None = []     # the solver's counts per problem, until timing
        if family in ("API", "Auto"):
            self.solver = rf.Auto(rtol=rtol, atol=ATOL)
        elif family in ("RODAS5", "RODAS5P"):
            self.solver = rf.Rosenbrock(method=family, rtol=rtol, atol=ATOL)
        elif family == "RADAU5":
            self.solver = rf.Radau(rtol=rtol, atol=ATOL)
        elif family == "DOP853":
            self.solver = rf.DOP853(rtol=rtol, atol=ATOL)
        elif family != "numbalsoda":
            self.solver = rf.Scipy(family, rtol=rtol, atol=ATOL)

    def all(self) -> list:
        """The shear stress of every problem of the case (the public API: one call each)."""
        if self.family == "API":
            return self.case.public(self.solver)
        return [self(p) for p in self.case.problems]

    def __call__(self, prob: Problem) -> np.ndarray:
        if self.family == "numbalsoda":
            Y, ok = numbalsoda.lsoda(self.pointers[prob.system.key], prob.y0, prob.clock,
                                     data=prob.c, rtol=self.rtol, atol=ATOL,
                                     mxstep=10_000_000)
            if not ok:
                raise RuntimeError(f"numbalsoda failed at rtol {self.rtol:g}")
        else:
            sol = self.solver.solve(prob.system, prob.y0, prob.c, prob.clock,
                                    jumps=prob.jumps)
            Y = sol.y
            if self.stats is not None:
                self.stats.append(sol.stats)
        return shear_stress(prob, Y)


def error(case: Case, stresses: list) -> float:
    """The case's error measure of ``stresses`` against its reference (nan -> inf)."""
    errs = []
    for s, ref in zip(stresses, case.reference, strict=True):
        if case.measure == "pointwise":
            mask = np.abs(ref) > STRESS_FLOOR
            errs.append(np.max(np.abs(s[mask] - ref[mask]) / np.abs(ref[mask])))
        elif case.measure == "amplitude":
            errs.append(np.max(np.abs(s - ref)) / np.max(np.abs(ref)))
        else:
            errs.append(abs(s[-1] - ref[-1]) / abs(ref[-1]))
    e = float(np.max(errs))
    return e if np.isfinite(e) else np.inf


@dataclass
class Result:
    """Error and repeated batch timings of one configuration on one case."""

    family: str
    rtol: float
    error: float = np.nan
    calls: int = 1                 # timed calls per repetition
    times_ms: list = field(default_factory=list)
    failure: str = ""
    stats: dict = field(default_factory=dict)

    @property
    def median_ms(self) -> float:
        return float(np.median(self.times_ms)) if self.times_ms else np.nan


def run_case(case: Case, rtols, repeats: int, batch_s: float, seed: int) -> list[Result]:
    """Errors, then interleaved timings (all configurations per repetition) of one case."""
    case.reference = [shear_stress(p, REFERENCE.solve(p.system, p.y0, p.c, p.clock,
                                                      jumps=p.jumps).y)
                      for p in case.problems]
    pointers = {}
    if numbalsoda is not None:
        for p in case.problems:
            if p.system.key not in pointers:
                pointers[p.system.key] = lsoda_function(p.system, p.system.size,
                                                        p.c.size).address
    families = [f for f in FAMILIES if f != "numbalsoda" or numbalsoda is not None]
    configs = [(f, r) for f in families for r in rtols] + [("API", DEFAULT_RTOL)]
    results, calls = [], []
    for family, rtol in dict.fromkeys(configs):
        if family == "Radau" and rtol < 1e-10:     # scipy: seconds per call, no new insight
            continue
        res, solve = Result(family, rtol), Solve(family, rtol, pointers, case)
        try:
            res.error = error(case, solve.all())                         # warm-up, error
            totals = {}
            for st in solve.stats:
                for key, value in st.items():
                    if value is not None:                   # a count this solver lacks
                        totals[key] = totals.get(key, 0) + value
            res.stats, solve.stats = totals, None          # counts of one call
            start = time.perf_counter()
            solve.all()
            once = time.perf_counter() - start
            res.calls = int(np.clip(round(batch_s / max(once, 1e-9)), 1, 200))
            calls.append((res, solve))
        except Exception as exc:                                   # noqa: BLE001 (reported)
            res.failure = f"{type(exc).__name__}: {exc}"[:200]
        results.append(res)
    rng = np.random.default_rng(seed)
    for _ in range(repeats):
        for k in rng.permutation(len(calls)):
            res, solve = calls[k]
            for _ in range(res.calls):
                start = time.perf_counter()
                solve.all()
                res.times_ms.append(1e3 * (time.perf_counter() - start))
    return results


def at_error(results: list[Result], family: str, target: float) -> float:
    """``family``'s time at error ``target``, interpolated log-log on its curve (nan
    outside the range it reached)."""
    pts = sorted((r.error, r.median_ms) for r in results
                 if r.family == family and np.isfinite(r.median_ms) and 0 < r.error < np.inf)
    for (e0, t0), (e1, t1) in zip(pts, pts[1:], strict=False):
        if e0 <= target <= e1 and e1 > e0:
            w = (np.log(target) - np.log(e0)) / (np.log(e1) - np.log(e0))
            return float(np.exp((1 - w) * np.log(t0) + w * np.log(t1)))
        if e0 == target:
            return t0
    return np.nan


COMMON_ERRORS = (1e-5, 1e-7, 1e-9, 1e-11)
READING = """## Reading the results

* **scipy.** Against scipy's `solve_ivp` Radau (Python callbacks to the same compiled
  functions) the compiled kernels are two to three orders of magnitude faster at equal
  error.
* **Compiled LSODA (numbalsoda)** is the peer to beat: the table above says where the
  default solver is ahead of it and where not, through the public API and kernel to kernel.
* **Why tight tolerances are hard for a Rosenbrock method.** On the startups RODAS5
  converges at fixed steps at an order well below its classical one (table above): the
  perimeter relaxes on `tau_p`, thousands of times faster than the strain clock, and a
  Rosenbrock method's order drops to its stage order on such stiff components (the
  Prothero-Robinson effect).  Radau IIA (stage order 3, stiffly accurate) does not lose its
  order there, which is why `rf.Auto` takes it below `rtol = 1e-8` on flows without kinks
  ([solver_choice.md](solver_choice.md)).
* **Why DOP853 on the oscillation.** In time, at `w = 1`, the tissue model is not stiff
  (LSODA runs its non-stiff Adams method there, no Jacobian at all).  Told where `|gd(t)|`
  has kinks, RODAS5 converges at fifth order and its error follows `rtol`, but every
  Rosenbrock step pays a fresh Jacobian, an LU and eight right-hand sides with their
  linear solves; the explicit DOP853 pays twelve right-hand sides and nothing else, so
  `rf.Auto` takes it on flows with kinks and switches to RODAS5 where its stiffness test
  fires (`rheoframe.solvers.dop853`).  On the startups (strain clock, stiff) DOP853 stops
  with `StiffnessError` at every tolerance: the failures in its rows.
"""


def counts(stats: dict) -> str:
    """``steps (rejected) | rhs / Jacobian evaluations`` cells; ``—`` where not reported."""
    steps = (f"{stats['steps']} ({stats.get('rejected', 0)})" if "steps" in stats
             else "—")
    evals = (f"{stats['rhs_evaluations']} / {stats['jacobian_evaluations']}"
             if "rhs_evaluations" in stats else "—")
    return f"{steps} | {evals}"


def fixed_step_orders(steps=(50, 100, 200, 400)) -> list[str]:
    """Observed convergence orders of RODAS5 and RODAS4 at fixed steps (markdown rows).

    Startup (``gd = 1e-3, p0 = 3.7``, strain 0..2) and oscillation (``p0 = 3.7``, one
    period, kinks given): the shear-stress error at 11 outputs against the reference, for
    ``steps`` equal steps; order = log2 of the error ratio of successive halvings.
    """
    model = rf.models.TissueModel(p0=3.7)
    rows = []
    for name, flow, span in (("startup", rf.Flow.simple_shear(1e-3), 2.0 / 1e-3),
                             ("oscillation", rf.Flow.oscillatory_shear(1.0, 1.0), 2 * np.pi)):
        prob = problem(model, flow, np.linspace(0.0, span, 11))
        ref = shear_stress(prob, REFERENCE.solve(prob.system, prob.y0, prob.c, prob.clock,
                                                 jumps=prob.jumps).y)
        for method in ("RODAS5", "RODAS4"):
            errs = []
            for k in steps:
                h = (prob.clock[-1] - prob.clock[0]) / k
                solver = rf.Rosenbrock(method, rtol=0.5, atol=1.0, first_step=h, max_step=h)
                y = solver.solve(prob.system, prob.y0, prob.c, prob.clock, jumps=prob.jumps).y
                errs.append(np.max(np.abs(shear_stress(prob, y) - ref)))
            orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
            rows.append(f"| {name} | {method} | " + " | ".join(f"{e:.2e}" for e in errs)
                        + " | " + ", ".join(f"{o:.1f}" for o in orders) + " |")
    return rows


def default_of(results: list[Result]) -> Result:
    """The default solver at its default tolerance, through the public API."""
    return next(r for r in results if r.family == "API" and r.rtol == DEFAULT_RTOL)


XLABEL = {"pointwise": r"error: max $|\Delta\Sigma| / |\Sigma_{ref}|$",
          "amplitude": r"error: max $|\Delta\Sigma|$ / max $|\Sigma_{ref}|$",
          "final": r"error: max $|\Delta\Sigma_{steady}| / \Sigma_{steady}$"}


def plot(all_results: dict, case_measure: dict, path: Path) -> None:
    names = list(all_results)
    fig, axes = plt.subplots(2, 2, figsize=(7.2, 5.6))
    fig.subplots_adjust(left=0.09, right=0.76, bottom=0.09, top=0.89, wspace=0.3,
                        hspace=0.42)
    for ax, name in zip(axes.flat, names, strict=False):
        results = all_results[name]
        for family in FAMILIES:
            pts = sorted((r.error, r.median_ms) for r in results
                         if r.family == family and np.isfinite(r.median_ms)
                         and 0 < r.error < np.inf)
            if pts:
                colour, marker = STYLE[family]
                ax.plot(*zip(*pts, strict=True), marker=marker, color=colour, ms=3.5, lw=1.0,
                        label=LABEL[family])
        d = default_of(results)
        ax.plot(d.error, d.median_ms, "*", color="k", ms=10, zorder=5,
                label="rheoframe default")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(name, fontsize=8)
        ax.set_xlabel(XLABEL[case_measure[name]], fontsize=7)
        ax.set_ylabel("median wall time (ms)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="major", lw=0.3, alpha=0.5)
    legend = {}                      # every solver drawn in any panel (DOP853: oscillation only)
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    order = [LABEL[f] for f in FAMILIES] + ["rheoframe default"]
    labels = [label for label in order if label in legend]
    handles = [legend[label] for label in labels]
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.78, 0.89), fontsize=7,
               frameon=False)
    fig.suptitle("Work-precision, TissueModel: rheoframe vs scipy and numbalsoda\n"
                 "(same compiled right-hand side; medians of interleaved repetitions)",
                 fontsize=8)
    fig.savefig(path, dpi=200)
    plt.close(fig)


def report(all_results: dict, settings: str, elapsed: float, out: Path,
           orders: list[str], load: float) -> str:
    versions = (f"Python {platform.python_version()}, numpy {np.__version__}, scipy "
                f"{scipy.__version__}, numba {numba.__version__}, numbalsoda "
                f"{getattr(numbalsoda, '__version__', 'installed') if numbalsoda else 'absent'}"
                f", rheoframe {rf.__version__}")
    lines = ["# Peers: rheoframe against scipy and compiled LSODA at equal error", "",
             f"Generated by `.venv/bin/python benchmarks/peers.py` on "
             f"{datetime.datetime.now():%Y-%m-%d %H:%M} ({platform.platform()}, "
             f"{os.cpu_count()} CPUs, {versions}); {settings}; the run took "
             f"{elapsed:.0f} s.", "",
             f"Load average (1 min) when the run started and ended: {load:.2f}, "
             f"{os.getloadavg()[0]:.2f}.  Every repetition ran all solvers of "
             "a case back to back in a random order and the times are medians over "
             "repetitions, so the *ratios* are fair even where other jobs share the machine "
             "and inflate the absolute times.", "",
             "What is compared, the cases and the error measures: see the docstring of "
             "`benchmarks/peers.py`.  All solvers integrate the same derived system with the "
             "same compiled right-hand side; only the integrator differs.", "",
             "![work-precision against peers](peers.png)", "",
             "## At rheoframe's default tolerance", "",
             "Time of each peer interpolated on its work-precision curve at the error of the "
             f"default solver through the public API (`rf.Auto()`, `rtol = {DEFAULT_RTOL:g}`);"
             " ratio = peer time / rheoframe time (> 1: rheoframe faster).  `—`: the "
             "peer's sweep does not bracket that error.", "",
             "| case | rheoframe ms | error | " + " | ".join(
                 f"{LABEL[f]} ms (ratio)" for f in FAMILIES[1:]) + " |",
             "|---|---|---|" + "---|" * (len(FAMILIES) - 1)]
    for name, results in all_results.items():
        d = default_of(results)
        cells = []
        for family in FAMILIES[1:]:
            t = at_error(results, family, d.error)
            cells.append("—" if not np.isfinite(t) else f"{t:.3g} ({t / d.median_ms:.2g}x)")
        lines.append(f"| {name} | {d.median_ms:.3g} | {d.error:.2e} | " + " | ".join(cells)
                     + " |")
    lines += ["", "## The default solver against compiled LSODA across tolerances", "",
              "numbalsoda's time / rheoframe's time, both interpolated on their "
              "work-precision curves at the same error (> 1: rheoframe faster; the "
              "issue's target is 1.5).  *public API*: `rf.Auto(rtol)` through "
              "`Startup(...).run(model, solver=...)` / `model.respond(...)`; *kernel*: "
              "`rf.Auto(rtol).solve(...)` on the bound system, as numbalsoda is timed.  "
              "`—`: a sweep does not bracket that error.", "",
              "| case | timing | " + " | ".join(f"error {e:.0e}" for e in COMMON_ERRORS)
              + " |", "|---|---|" + "---|" * len(COMMON_ERRORS)]
    for name, results in all_results.items():
        for family, what in (("API", "public API"), ("Auto", "kernel")):
            cells = []
            for e in COMMON_ERRORS:
                ours, theirs = at_error(results, family, e), at_error(results, "numbalsoda", e)
                cells.append(f"{theirs / ours:.2g}" if np.isfinite(ours * theirs) else "—")
            lines.append(f"| {name} | {what} | " + " | ".join(cells) + " |")
    lines += ["", "## Fixed-step convergence of the Rosenbrock methods", "",
              "Shear-stress error at 50, 100, 200, 400 equal steps and the observed order "
              "(RODAS5 is fifth order, RODAS4 fourth, on smooth non-stiff problems); see "
              "`fixed_step_orders`.", "",
              "| case | method | 50 | 100 | 200 | 400 | observed orders |",
              "|---|---|---|---|---|---|---|", *orders,
              "", READING, "", "## Every run", ""]
    for name, results in all_results.items():
        lines += [f"### {name}", "", "| solver | rtol | error | median ms | timed calls | "
                  "steps (rejected) | rhs / Jacobian evaluations | failure |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in results:
            tag = " (default)" if r.family == "API" and r.rtol == DEFAULT_RTOL else ""
            lines.append(f"| {LABEL[r.family]}{tag} | {r.rtol:.0e} | {r.error:.2e} | "
                         f"{r.median_ms:.4g} | {len(r.times_ms)} | {counts(r.stats)} | "
                         f"{r.failure or ''} |")
        lines.append("")
    if numbalsoda is None:
        lines += ["numbalsoda is not installed: its rows are missing.", ""]
    text = "\n".join(lines)
    (out / "peers.md").write_text(text)
    return text


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run (small, fast)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: docs/, --quick: a temp dir)")
    parser.add_argument("--repeats", type=int, default=None, help="timing repetitions")
    parser.add_argument("--seed", type=int, default=0, help="seed of the run order")
    args = parser.parse_args(argv)
    out = args.out or (Path(tempfile.mkdtemp()) if args.quick else ROOT / "docs")
    out.mkdir(parents=True, exist_ok=True)
    rtols = (1e-5, 1e-8) if args.quick else tuple(10.0 ** -k for k in range(4, 13))
    repeats = args.repeats or (2 if args.quick else 7)
    batch_s = 0.002 if args.quick else 0.02
    load = os.getloadavg()[0]
    start = time.perf_counter()
    all_results, case_measure = {}, {}
    for k, case in enumerate(cases(args.quick)):
        case_measure[case.name] = case.measure
        t0 = time.perf_counter()
        all_results[case.name] = run_case(case, rtols, repeats, batch_s, args.seed + k)
        print(f"{case.name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    settings = (f"rtol {rtols[0]:g} .. {rtols[-1]:g}, atol {ATOL:g}, {repeats} interleaved "
                f"repetitions of up to ~{1e3 * batch_s:g} ms of individually timed calls per "
                f"configuration")
    plot(all_results, case_measure, out / "peers.png")
    print(report(all_results, settings, time.perf_counter() - start, out, fixed_step_orders(),
                 load))
    print(f"wrote {out / 'peers.md'} and {out / 'peers.png'}", file=sys.stderr)


if __name__ == "__main__":
    main()
