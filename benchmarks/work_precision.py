"""Work-precision benchmark of the startup solvers, the flow-curve grid and process start.

Run from the repository root::

    .venv/bin/python benchmarks/work_precision.py           # full run, writes docs/
    .venv/bin/python benchmarks/work_precision.py --quick   # smoke run, writes to a temp dir

What is measured
----------------
* **Startup solves.** Shear startup of :class:`~rheoframe.models.TissueModel` to strain 10
  with 2001 outputs, for ``gd`` in {1e-6, 1e-3} and ``p0`` in {3.6, 4.0}.  Every solver
  integrates the same derived system (``q = p - p0``, ``a / gd``, strain as the clock).  The
  reference is ``rf.Scipy("Radau", rtol=1e-12, atol=1e-20)``.
* **Error measure** (the project's accuracy criterion): the largest pointwise relative
  shear-stress error, ``max_i |S_i - S_ref,i| / |S_ref,i|`` over the outputs ``i`` where
  ``|S_ref,i| > 1e-8``.
* **Work.** The median wall time (``time.perf_counter``) of the whole
  ``Startup(...).run(model, solver=...)`` call, after one warm-up call, over as many repeats as
  fit a per-run time budget (hundreds for the compiled solver, a few for the slow scipy ones),
  with the solver's own step and evaluation counts from ``Response.info["stats"]``.
* **Solver paths.** The default ``rf.Rosenbrock()`` (RODAS5 at its default ``rtol``); RODAS5,
  RODAS4, ``solve_ivp`` Radau, BDF and LSODA and ``odeint`` over ``rtol`` = 1e-4 .. 1e-10 with
  ``atol`` = 1e-14 (a failed run is retried at a smaller ``atol`` and every failure is listed).
* **Speed-up at equal error.** Radau's time at the default solver's error, interpolated
  linearly in log(time) against log(error) between the two neighbouring runs of its
  tolerance sweep that bracket that error; the cheapest Radau run whose error is at most the
  default's is reported alongside.
* **Flow-curve grid**: 11 ``p0`` (3.50 .. 4.00) x 71 rates (``logspace(-6, 1, 71)``), median
  wall time of the whole grid.
* **Process start**: wall time of ``rheoframe figures`` in a subprocess with empty caches
  (cold), with only the generated-code cache empty, and again with the caches it filled (warm).

The tables go to stdout and to ``work_precision.md``, the plot to ``work_precision.png``, both
in ``--out`` (default ``docs/``; ``--quick`` defaults to a temporary directory).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import subprocess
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

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after selecting the backend)

ROOT = Path(__file__).resolve().parents[1]
CASES = [(1e-6, 3.6), (1e-6, 4.0), (1e-3, 3.6), (1e-3, 4.0)]
STRAIN = 10.0
N_OUT = 2001
STRESS_FLOOR = 1e-8
ATOL = 1e-14
ATOL_RETRIES = (1e-16, 1e-18)
ERROR_TARGET = 1e-6
TIME_TARGET_MS = 0.5
SPEEDUP_TARGET = 100.0
FLOW_P0 = np.round(np.arange(3.50, 4.0001, 0.05), 2)
FLOW_RATES = np.logspace(-6, 1, 71)
FAMILIES = ("RODAS5", "RODAS4", "Radau", "BDF", "LSODA", "odeint")
ERROR_MEASURE = (f"error = max over outputs of |S - S_ref| / |S_ref| where |S_ref| > "
                 f"{STRESS_FLOOR:g} (S = shear stress; reference: solve_ivp Radau, "
                 f"rtol 1e-12, atol 1e-20)")
ERROR_COLUMN = f"error: max \\|S-S_ref\\|/\\|S_ref\\|, \\|S_ref\\| > {STRESS_FLOOR:g}"


@dataclass
class Run:
    """One solver configuration on one case: its error, median time and statistics."""

    family: str
    rtol: float
    atol: float
    error: float = np.nan
    median_ms: float = np.nan
    min_ms: float = np.nan
    repeats: int = 0
    stats: dict = field(default_factory=dict)
    failures: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return np.isfinite(self.median_ms)


@dataclass
class Settings:
    """Sweep and timing sizes (full run or ``--quick``)."""

    rtols: tuple
    budget_s: float
    default_budget_s: float
    max_repeats: int
    min_repeats: int
    flow_repeats: int
    figures_n: int
    warm_repeats: int


FULL = Settings(rtols=tuple(10.0 ** -k for k in range(4, 11)), budget_s=0.6, default_budget_s=2.0,
                max_repeats=5000, min_repeats=3, flow_repeats=100, figures_n=2001,
                warm_repeats=3)
QUICK = Settings(rtols=(1e-5, 1e-8), budget_s=0.05, default_budget_s=0.05, max_repeats=50,
                 min_repeats=1, flow_repeats=3, figures_n=101, warm_repeats=1)


def make_solver(family: str, rtol: float, atol: float):
    """The solver object of one configuration."""
    if family in ("RODAS5", "RODAS4"):
        return rf.Rosenbrock(method=family, rtol=rtol, atol=atol)
    if family == "odeint":
        return rf.Odeint(rtol=rtol, atol=atol)
    return rf.Scipy(family, rtol=rtol, atol=atol)


def relative_error(shear: np.ndarray, reference: np.ndarray) -> float:
    """Largest pointwise relative error where ``|reference| > STRESS_FLOOR`` (nan -> inf)."""
    mask = np.abs(reference) > STRESS_FLOOR
    err = np.abs(shear[mask] - reference[mask]) / np.abs(reference[mask])
    return float(np.max(err)) if np.all(np.isfinite(err)) else np.inf


def time_ms(call, budget_s: float, min_repeats: int,
            max_repeats: int) -> tuple[float, float, int]:
    """Median and minimum wall time of ``call()`` in ms after one warm-up call, and the
    repeat count.

    The warm-up call's duration sets the count: as many repeats as fit in ``budget_s``,
    clipped to ``[min_repeats, max_repeats]``.
    """
    start = time.perf_counter()
    call()
    first = time.perf_counter() - start
    repeats = int(np.clip(budget_s / max(first, 1e-9), min_repeats, max_repeats))
    times = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        call()
        times[i] = time.perf_counter() - start
    return float(np.median(times)) * 1e3, float(np.min(times)) * 1e3, repeats


def measure(protocol, model, reference, family, rtol, settings, budget_s,
            solver=None) -> Run:
    """Error, median time (repeats for about ``budget_s``) and statistics of one configuration.

    With ``solver`` given, that object is timed as is; otherwise the configuration is built
    at ``atol = ATOL`` and, if it fails, retried at each of ``ATOL_RETRIES``.
    """
    attempts = [(solver.atol, solver)] if solver is not None else [
        (atol, make_solver(family, rtol, atol)) for atol in (ATOL, *ATOL_RETRIES)]
    failures = []
    for atol, chosen in attempts:
        try:
            response = protocol.run(model, solver=chosen)
        except rf.SolverError as exc:
            failures.append(f"{family} rtol={rtol:g} atol={atol:g}: "
                            f"{str(exc).splitlines()[0]}")
            continue
        timing = time_ms(lambda s=chosen: protocol.run(model, solver=s), budget_s,
                         settings.min_repeats, settings.max_repeats)
        return Run(family, rtol, atol, relative_error(response.shear_stress, reference), *timing,
                   dict(response.info["stats"]), failures)
    return Run(family, rtol, attempts[-1][0], failures=failures)


def run_case(rate: float, p0: float, settings: Settings) -> tuple[Run, list[Run], dict]:
    """The default solver and every sweep on one case; returns (default, sweep, reference)."""
    protocol = rf.protocols.Startup(rate=rate, strain=STRAIN, n=N_OUT)
    model = rf.models.TissueModel(p0=p0)
    start = time.perf_counter()
    ref = protocol.run(model, solver=rf.Scipy("Radau", rtol=1e-12, atol=1e-20))
    ref_info = {"seconds": time.perf_counter() - start, "stats": ref.info["stats"],
                "points": int(np.sum(np.abs(ref.shear_stress) > STRESS_FLOOR)),
                "max_stress": float(np.max(np.abs(ref.shear_stress)))}
    default_solver = rf.Rosenbrock()
    default = measure(protocol, model, ref.shear_stress, "default RODAS5",
                      default_solver.rtol, settings, settings.default_budget_s, default_solver)
    sweep = [measure(protocol, model, ref.shear_stress, family, rtol, settings,
                     settings.budget_s)
             for family in FAMILIES for rtol in settings.rtols]
    return default, sweep, ref_info


def radau_at_error(sweep: list[Run], target: float) -> tuple[float, Run | None]:
    """Radau's time at ``target`` error: (log-log interpolated ms, cheapest run with error <=
    target).

    The interpolation uses the first pair of consecutive tolerances (loose to tight) whose
    errors bracket ``target``; nan if none does.
    """
    radau = sorted((r for r in sweep if r.family == "Radau" and r.ok), key=lambda r: -r.rtol)
    interpolated = np.nan
    for loose, tight in zip(radau, radau[1:], strict=False):
        if loose.error > target >= tight.error:
            w = np.log(target / loose.error) / np.log(tight.error / loose.error)
            interpolated = float(np.exp((1 - w) * np.log(loose.median_ms)
                                        + w * np.log(tight.median_ms)))
            break
    good = [r for r in radau if r.error <= target]
    return interpolated, min(good, key=lambda r: r.median_ms) if good else None


def time_flow_grid(settings: Settings) -> tuple[float, int, str]:
    """Median ms of the 11 x 71 flow-curve grid, the repeat count and the method used.

    Each repeat builds the protocol and the 11 models and runs them, as a user would.
    """
    method = str(rf.protocols.FlowCurve(FLOW_RATES).run(
        rf.models.TissueModel(p0=float(FLOW_P0[0]))).info.get("method", "?"))

    def grid():
        for p0 in FLOW_P0:
            rf.protocols.FlowCurve(FLOW_RATES).run(rf.models.TissueModel(p0=float(p0)))

    ms, _, repeats = time_ms(grid, 0.0, settings.flow_repeats, settings.flow_repeats)
    return ms, repeats, method


def figures_process(cache: Path, numba_cache: Path | None, n: int) -> tuple[float, float, str]:
    """Run ``rheoframe figures`` in a fresh process.

    Returns the wall time (s), the CLI's own "in total" time (s) and "ok" or the last line
    of its error output when it fails.
    """
    env = dict(os.environ, RHEOFRAME_CACHE_DIR=str(cache))
    env.pop("NUMBA_CACHE_DIR", None)
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    exe = Path(sys.executable).with_name("rheoframe")
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        done = subprocess.run([str(exe), "figures", "--out", out, "--n", str(n)], env=env,
                              capture_output=True, text=True, check=False)
        wall = time.perf_counter() - start
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["no error output"])[-1]
        return wall, np.nan, f"FAILED (exit {done.returncode}): {tail}"
    found = re.search(r"([0-9.]+) s in total", done.stderr)
    return wall, float(found.group(1)) if found else np.nan, "ok"


def time_process_start(settings: Settings) -> list[tuple[str, float, float, str]]:
    """Cold and warm ``rheoframe figures`` processes: rows of (label, wall s, CLI s, status)."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        gen, nb, gen_only = Path(tmp, "generated"), Path(tmp, "numba"), Path(tmp, "generated2")
        for path in (gen, nb, gen_only):
            path.mkdir()
        rows.append(("cold: empty RHEOFRAME_CACHE_DIR and empty NUMBA_CACHE_DIR "
                     "(sympy + every numba compile)",
                     *figures_process(gen, nb, settings.figures_n)))
        for i in range(settings.warm_repeats):
            rows.append((f"warm #{i + 1}: the caches the cold run filled",
                         *figures_process(gen, nb, settings.figures_n)))
        rows.append(("generated-code cache empty, numba kernel cache in the package "
                     "`__pycache__` as installed", *figures_process(gen_only, None,
                                                                    settings.figures_n)))
    return rows


def fmt(x: float, spec: str = ".2e", suffix: str = "") -> str:
    """``x`` formatted with ``spec`` and ``suffix``, or a dash when it is not finite."""
    return "—" if not np.isfinite(x) else format(x, spec) + suffix


def case_table(rate, p0, default: Run, sweep: list[Run], ref_info: dict) -> list[str]:
    """Markdown table of one case."""
    lines = [f"### gd = {rate:g}, p0 = {p0:g}", "",
             f"Reference: {ref_info['seconds']:.2f} s, {ref_info['stats']}; "
             f"{ref_info['points']} of {N_OUT} outputs have |S_ref| > {STRESS_FLOOR:g} "
             f"(max |S_ref| = {ref_info['max_stress']:.3g}).", "",
             ERROR_MEASURE + ".", "",
             f"| solver | rtol | atol | {ERROR_COLUMN} | median ms | min ms | repeats | steps | "
             "rhs evals | jac evals |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in [default, *sweep]:
        if not r.ok:
            lines.append(f"| {r.family} | {r.rtol:.0e} | {r.atol:.0e} | failed | — | — | — | — "
                         "| — | — |")
            continue
        st = r.stats
        lines.append(f"| {r.family} | {r.rtol:.0e} | {r.atol:.0e} | {fmt(r.error)} | "
                     f"{fmt(r.median_ms, '.3f')} | {fmt(r.min_ms, '.3f')} | {r.repeats} | "
                     f"{st.get('steps', '—')} | "
                     f"{st.get('rhs_evaluations', '—')} | {st.get('jacobian_evaluations', '—')} |")
    return lines


def summary_table(results) -> list[str]:
    """Markdown summary: default time and error, Radau at equal error, speed-ups."""
    lines = [f"Default = `rf.Rosenbrock()`. {ERROR_MEASURE}.", "",
             "| case | default median ms | default error | Radau ms at equal error "
             "(log-log interpolated) | speed-up (interpolated) | cheapest Radau run with "
             "error <= default's: rtol, error, ms | speed-up (cheapest) | "
             f"<= {TIME_TARGET_MS} ms, error <= {ERROR_TARGET:g}, >= {SPEEDUP_TARGET:g}x |",
             "|---|---|---|---|---|---|---|---|"]
    for (rate, p0), (default, sweep, _) in results.items():
        interp, cheapest = radau_at_error(sweep, default.error)
        speedup = interp / default.median_ms
        if cheapest is None:
            cheap_txt, cheap_speedup = "none", np.nan
        else:
            cheap_txt = (f"{cheapest.rtol:.0e}, {cheapest.error:.2e}, "
                         f"{cheapest.median_ms:.1f}")
            cheap_speedup = cheapest.median_ms / default.median_ms
        meets = (default.median_ms <= TIME_TARGET_MS and default.error <= ERROR_TARGET
                 and speedup >= SPEEDUP_TARGET)
        lines.append(f"| gd = {rate:g}, p0 = {p0:g} | {fmt(default.median_ms, '.3f')} | "
                     f"{fmt(default.error)} | {fmt(interp, '.1f')} | {fmt(speedup, '.0f', 'x')} | "
                     f"{cheap_txt} | {fmt(cheap_speedup, '.0f', 'x')} | "
                     f"{'yes' if meets else 'NO'} |")
    return lines


def failure_lines(results) -> list[str]:
    failures = [f"- gd = {rate:g}, p0 = {p0:g}: {f}" for (rate, p0), (d, sweep, _)
                in results.items() for r in [d, *sweep] for f in r.failures]
    return ["Solver failures (each retried at a smaller atol, up to "
            f"{ATOL_RETRIES[-1]:g}):", "", *(failures or ["- none"])]


def plot(results, path: Path) -> None:
    """Error vs median time, log-log, one panel per case, one line per solver path."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5), sharex=True, sharey=True)
    for ax, ((rate, p0), (default, sweep, _)) in zip(axes.flat, results.items(), strict=True):
        for family in FAMILIES:
            runs = [r for r in sweep if r.family == family and r.ok]
            ax.loglog([r.median_ms for r in runs], [max(r.error, 1e-16) for r in runs],
                      "o-", ms=4, label=family)
        ax.loglog(default.median_ms, default.error, "k*", ms=14,
                  label=f"default (RODAS5, rtol {default.rtol:g})")
        ax.axhline(ERROR_TARGET, color="0.6", ls="--", lw=0.8)
        ax.axvline(TIME_TARGET_MS, color="0.6", ls=":", lw=0.8)
        ax.set_title(f"startup, gd = {rate:g}, p0 = {p0:g}")
        ax.grid(True, which="major", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("median wall time of Startup(...).run [ms]")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"max rel. shear-stress error (|S_ref| > {STRESS_FLOOR:g})")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=7, fontsize=8)
    fig.suptitle("Work-precision: tissue-model startup to strain 10, 2001 outputs "
                 "(dashed: 1e-6 error, dotted: 0.5 ms)")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def environment() -> str:
    return (f"{platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
            f"numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}, "
            f"rheoframe {rf.__version__}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short smoke run")
    parser.add_argument("--out", type=Path, default=None,
                        help="where to write the .md and .png (default: docs/, or a temporary "
                             "directory with --quick)")
    args = parser.parse_args(argv)
    settings = QUICK if args.quick else FULL
    out = args.out or (Path(tempfile.mkdtemp(prefix="work_precision_")) if args.quick
                       else ROOT / "docs")
    out.mkdir(parents=True, exist_ok=True)
    command = " ".join([".venv/bin/python", "benchmarks/work_precision.py", *(argv or [])])
    started = time.perf_counter()

    results = {}
    sections = []
    for rate, p0 in CASES:
        results[(rate, p0)] = run_case(rate, p0, settings)
        table = case_table(rate, p0, *results[(rate, p0)])
        print("\n".join(table) + "\n", flush=True)
        sections += [*table, ""]
    summary = summary_table(results)
    failures = failure_lines(results)
    print("\n".join(["## Summary", "", *summary, "", *failures, ""]), flush=True)

    grid_ms, grid_repeats, grid_method = time_flow_grid(settings)
    grid = [f"Flow-curve grid, {FLOW_P0.size} p0 x {FLOW_RATES.size} rates "
            f"(`FlowCurve(rates).run(TissueModel(p0))`, method: {grid_method}): "
            f"median {grid_ms:.3f} ms over {grid_repeats} repeats."]
    print(grid[0], flush=True)
    starts = time_process_start(settings)
    start_table = [f"`rheoframe figures --out <tmpdir> --n {settings.figures_n}` in a fresh "
                   "process:", "", "| process | wall s | CLI's own 'in total' s | status |",
                   "|---|---|---|---|",
                   *(f"| {label} | {wall:.2f} | {fmt(own, '.2f')} | {status} |"
                     for label, wall, own, status in starts)]
    print("\n".join(start_table), flush=True)

    plot(results, out / "work_precision.png")
    stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    doc = ["# Work-precision benchmark", "",
           f"Generated by `{command}` on {stamp} ({environment()}); "
           f"the run took {time.perf_counter() - started:.0f} s.", "",
           "Shear startup of `TissueModel`, strain 0..10, 2001 outputs. Work = median wall time "
           "of the whole `Startup(...).run(model, solver=...)` call after a warm-up call. "
           f"Accuracy: {ERROR_MEASURE}.", "", "![work-precision](work_precision.png)", "",
           "## Summary", "", *summary, "",
           "Speed-up (interpolated) = Radau's time interpolated on its log-log work-precision "
           "curve at the default solver's error, divided by the default's time.", "",
           *failures, "", *grid, "", *start_table, "", "## Per case", "", *sections]
    (out / "work_precision.md").write_text("\n".join(doc) + "\n")
    print(f"wrote {out / 'work_precision.md'} and {out / 'work_precision.png'} "
          f"in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
