"""Jacobian choices for rheoframe.fit: accuracy and cost, and the wall time of a joint fit.

A joint fit of the tissue model to 8 curves (startup stress + perimeter and flow curves at
four p0, 2 % noise) varying p0*, alpha, beta, tau_p.  For each Jacobian method (central,
forward, scipy's 2-point differences, forward sensitivities) and integrator tolerance: the
error of one Jacobian against a tight reference, its wall time, and the whole fit (wall
time, evaluations, largest parameter deviation from the reference fit, in standard errors).
The reference is the sensitivity Jacobian at rtol 1e-12; it is checked against central
differences at rtol 1e-12 (step 1e-4) and the difference of the two is printed (the
differences' truncation error, ~h^2).

Times are the best of 5 Jacobians and of 3 fits.  Then one curve's Jacobian block, central
differences against sensitivities, for a startup and a flow curve.

Run: ``python benchmarks/fit_jacobian.py [--out DIR]`` (prints tables, saves a plot).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import rheoframe as rf
import rheoframe.fit as rff
from rheoframe.solvers import Rosenbrock

TRUE = {"p0_star": 3.85, "alpha": 0.36, "beta": 2.0, "tau_p": 0.1}


def datasets(seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for p0 in (3.6, 3.75, 3.9, 4.0):
        m = rf.models.TissueModel(p0=p0, **TRUE)
        c = rff.result_columns(rf.protocols.Startup(rate=1e-3, strain=10.0, n=101).run(m))
        err = {"shear_stress": np.full(101, 0.01), "perimeter": np.full(101, 0.005)}
        out.append(rff.Dataset("Startup", "strain", c["strain"],
                               {k: c[k] + e * rng.normal(size=101) for k, e in err.items()},
                               err, {"rate": 1e-3}, {"p0": p0}, f"startup {p0}"))
        rates = np.geomspace(1e-3, 1.0, 10)
        y = rff.result_columns(rf.protocols.FlowCurve(rates).run(m))["shear_stress"]
        e = 0.02 * np.abs(y)
        out.append(rff.Dataset("FlowCurve", "rate", rates, {"shear_stress": y + e *
                               rng.normal(size=10)}, {"shear_stress": e}, {}, {"p0": p0},
                               f"flow {p0}"))
    return out


def problem(data, jacobian: str, rtol: float) -> rff.FitProblem:
    return rff.FitProblem("TissueModel", data, list(TRUE), solver=Rosenbrock(rtol=rtol),
                          jacobian=jacobian,
                          initial={"p0_star": 3.8, "alpha": 0.3, "beta": 1.7, "tau_p": 0.2})


REPEAT = 5         # one Jacobian: the best of this many (the machine is loaded)
FIT_REPEAT = 3     # whole fit: the best of this many


def _best(call, repeat: int):
    """``(value, least wall time)`` of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        clock = time.perf_counter()
        value = call()
        times.append(time.perf_counter() - clock)
    return value, min(times)


def per_curve(data) -> None:
    """Wall time of one curve's Jacobian block, central differences against sensitivities
    (rtol 1e-10), best of REPEAT; and the steps of a state-only and an augmented startup.
    """
    from rheoframe.fit.sensitivities import dataset_jacobian

    theta = np.array(list(TRUE.values()))
    central, sens = problem(data, "central", 1e-10), problem(data, "sensitivity", 1e-10)
    print(f"{'curve':>14} {'central ms':>11} {'sensitivity ms':>15}")
    for d in data[:2]:
        _, tc = _best(lambda d=d: central._differences(
            lambda th: central._residuals_of(th, d), theta, None, True), REPEAT)
        _, ts = _best(lambda d=d: dataset_jacobian(sens, theta, d), REPEAT)
        print(f"{d.label:>14} {1e3 * tc:>11.1f} {1e3 * ts:>15.1f}")


def _central(prob: rff.FitProblem, theta: np.ndarray, rel: float) -> np.ndarray:
    """Central differences of the residuals with steps ``rel max(|theta_j|, 1e-3)``."""
    cols = []
    for j, t in enumerate(theta):
        h = rel * max(abs(t), 1e-3)
        up, down = theta.copy(), theta.copy()
        up[j] += h
        down[j] -= h
        cols.append((prob.residuals(up) - prob.residuals(down)) / (2 * h))
    return np.stack(cols, axis=1)


def main(out: Path) -> None:
    data = datasets()
    ref = problem(data, "central", 1e-12)
    theta = np.array(list(TRUE.values()))
    J_ref = problem(data, "sensitivity", 1e-12).jacobian(theta)
    scale = np.abs(J_ref).max(axis=0)
    J_central = ref.jacobian(theta)
    check = np.abs(J_central - J_ref).max(axis=0) / scale
    halved = np.abs(_central(ref, theta, 5e-5) - J_ref).max(axis=0) / scale
    reference_fit = rff.fit(ref)
    rows = []
    for method, rtol in [("central", 1e-10), ("forward", 1e-10), ("2-point", 1e-10),
                         ("sensitivity", 1e-10), ("central", 1e-7), ("2-point", 1e-7),
                         ("sensitivity", 1e-7), ("sensitivity", 1e-5)]:
        prob = problem(data, method, rtol)
        if method == "2-point":
            from scipy.optimize._numdiff import approx_derivative

            r0 = prob.residuals(theta)
            J, t_jac = _best(lambda prob=prob, r0=r0: approx_derivative(
                prob.residuals, theta, f0=r0, method="2-point"), REPEAT)
        else:
            prob.jacobian(theta)                     # compiles (sensitivities) once
            J, t_jac = _best(lambda prob=prob: prob.jacobian(theta), REPEAT)
        err = float(np.max(np.abs(J - J_ref).max(axis=0) / scale))
        res = min((rff.fit(prob) for _ in range(FIT_REPEAT)), key=lambda r: r.wall_time)
        dev = float(np.max(np.abs(res.values - reference_fit.values) / reference_fit.errors))
        rows.append((method, rtol, err, t_jac, res.wall_time, res.nfev, dev))
    print(f"joint fit: {len(data)} curves, {ref.n_points} points, 4 parameters; reference "
          f"fit {reference_fit.wall_time:.2f} s, reduced chi2 {reference_fit.reduced_chi2:.3f}")
    print("reference check, central differences at rtol 1e-12 against sensitivities at "
          "rtol 1e-12, per parameter (rel. to column max): "
          + ", ".join(f"{n} {e:.1e}" for n, e in zip(TRUE, check, strict=True))
          + "; with the step halved: "
          + ", ".join(f"{n} {e:.1e}" for n, e in zip(TRUE, halved, strict=True)))
    print("(timings on a loaded machine: 2 cores shared by several jobs)")
    print(f"{'jacobian':>11} {'rtol':>7} {'J error':>9} {'J time s':>9} {'fit s':>7} "
          f"{'nfev':>5} {'max dev/err':>12}")
    for method, rtol, err, tj, tf, nfev, dev in rows:
        print(f"{method:>11} {rtol:>7.0e} {err:>9.2e} {tj:>9.3f} {tf:>7.2f} {nfev:>5d} "
              f"{dev:>12.2e}")
    per_curve(data)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    colors = {"central": "C0", "forward": "C1", "2-point": "C2", "sensitivity": "C3"}
    for method, rtol, err, tj, tf, _n, _d in rows:
        for ax, t in zip(axes, (tj, tf), strict=True):
            ax.loglog(t, err, "o", color=colors[method],
                      label=method if rtol == 1e-10 else None)
            ax.annotate(f"{rtol:.0e}", (t, err), fontsize=7, xytext=(4, 2),
                        textcoords="offset points")
    axes[0].set_xlabel("one Jacobian, wall time (s)")
    axes[1].set_xlabel("whole fit, wall time (s)")
    axes[0].set_ylabel("Jacobian error (rel. to column max)")
    axes[0].legend(fontsize=7, title="method (labels: rtol)", title_fontsize=7)
    fig.suptitle("rheoframe.fit Jacobians, 8 curves, 4 parameters (loaded 2-core machine)",
                 fontsize=9)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "fit_jacobian.png", dpi=110)
    print(f"saved {out / 'fit_jacobian.png'}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("docs"))
    main(parser.parse_args().out)
