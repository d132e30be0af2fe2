"""Bounded nonlinear least squares (``scipy.optimize.least_squares``), with multi-start."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from .problem import FitProblem
from .report import FitResult

__all__ = ["fit", "start_points"]


def start_points(problem: FitProblem, starts: int, seed: int) -> list[np.ndarray]:
    """The initial point, then ``starts - 1`` random ones inside the bounds.

    A parameter bounded on both sides is drawn uniformly between them (log-uniformly when
    the bounds span more than a decade of positive values); one with an open-ended range
    log-uniformly within a factor 3 of its initial value (or, if that is 0, normally with
    unit width), clipped to the bounds.
    """
    if int(starts) != starts or starts < 1:
        raise ValueError(f"starts = {starts!r} must be an integer >= 1")
    rng = np.random.default_rng(seed)
    points = [problem.theta0.copy()]
    for _ in range(int(starts) - 1):
        theta = np.empty_like(problem.theta0)
        for j, (t, a, b) in enumerate(zip(problem.theta0, problem.lower, problem.upper,
                                          strict=True)):
            if np.isfinite(a) and np.isfinite(b):
                if a > 0 and b / a > 10:
                    theta[j] = np.exp(rng.uniform(np.log(a), np.log(b)))
                else:
                    theta[j] = rng.uniform(a, b)
            elif t != 0:
                theta[j] = t * np.exp(rng.uniform(-np.log(3), np.log(3)))
            else:
                theta[j] = rng.normal()
        points.append(np.clip(theta, problem.lower, problem.upper))
    return points


def fit(problem: FitProblem, *, starts: int = 1, seed: int = 0, max_nfev: int | None = None,
        ftol: float = 1e-10, xtol: float = 1e-10, gtol: float = 1e-10,
        scale_covariance: bool | None = None, verbose: int = 0) -> FitResult:
    """Fit ``problem``; returns the report of the best of ``starts`` starts.

    Parameters
    ----------
    problem : FitProblem
    starts : int
        Number of starts: the initial point plus ``starts - 1`` random ones
        (:func:`start_points`, reproducible with ``seed``).
    seed : int
        Seed of the random starts.
    max_nfev : int, optional
        Function-evaluation limit per start (default: scipy's, ``100 k``).
    ftol, xtol, gtol : float
        Termination tolerances of ``least_squares``.
    scale_covariance : bool, optional
        Scale the covariance by the reduced chi-square.  Default: only when the data carry
        no errors.  Set it where the errors are known but the model is only approximate
        (e.g. the continuum model against vertex simulations), as lmfit does by default.
    verbose : int
        ``least_squares`` verbosity.
    """
    clock = time.perf_counter()
    problem.failures = 0
    jac = "2-point" if problem.jacobian_method == "2-point" else (
        lambda theta: problem.jacobian(theta))
    best: Any = None
    costs: list[float] = []
    nfev = 0
    for theta in start_points(problem, starts, seed):
        sol = least_squares(problem.residuals, theta, jac=jac,
                            bounds=(problem.lower, problem.upper), x_scale="jac",
                            method="trf", ftol=ftol, xtol=xtol, gtol=gtol, max_nfev=max_nfev,
                            verbose=verbose)
        costs.append(float(2 * sol.cost))
        nfev += int(sol.nfev)
        if best is None or sol.cost < best.cost:
            best = sol
    r = problem.residuals(best.x)
    J = problem.jacobian(best.x, r) if problem.jacobian_method != "2-point" else best.jac
    at_bounds = [n for n, a in zip(problem.vary, best.active_mask, strict=True) if a != 0]

    def split(res: np.ndarray) -> list[dict[str, np.ndarray]]:
        out, i = [], 0
        for d in problem.datasets:
            part = {}
            for name in d.observed:
                part[name] = res[i:i + d.x.size]
                i += d.x.size
            out.append(part)
        return out

    fixed = [{"label": d.label, "values": {k: v for k, v in problem.values(best.x, d).items()
                                            if k not in problem.vary}}
             for d in problem.datasets]
    weighted = all(problem.weighted)
    scale = (not weighted) if scale_covariance is None else bool(scale_covariance)
    return FitResult.from_jacobian(
        problem.vary, best.x, np.asarray(J), r, weighted=weighted, scaled=scale, split=split,
        at_bounds=at_bounds, fixed=fixed, success=bool(best.success),
        message=str(best.message), nfev=nfev, starts=costs,
        wall_time=time.perf_counter() - clock, model=problem.model.__name__,
        datasets=[d.describe() for d in problem.datasets], failures=problem.failures)
