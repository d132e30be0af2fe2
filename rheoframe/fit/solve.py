"""Bounded nonlinear least squares (``scipy.optimize.least_squares``), with multi-start.

**Relative noise.**  Data without errors get unit weights, which is right for noise of one
size everywhere.  Data spanning decades (a flow curve) usually carry relative noise, and
unit weights then fit the large values only and underestimate the errors (measured in
``docs/fitting.md``).  After an unweighted fit, :func:`fit` checks each column (pooled over
the data sets) for residuals that grow with the signal: a slope ``b > 0.3``, at least 2
standard errors above 0, of ``log |studentized residual|`` against ``log |fit|``, over at
least a decade of ``|fit|`` and 6 points (:func:`residual_growth`).  The residuals are
studentized, ``r_i / sqrt(1 - h_ii)`` with ``h`` the leverages of the Jacobian, because
the fit pulls its most influential points, the large values, towards the curve and so
flattens the slope.  It then warns and points to relative errors (``<name>_error``
columns, or ``relative_error`` in :func:`~rheoframe.fit.from_frame` and the spec).
Measured on tissue flow curves (3 ``p0`` x 12 rates, 2 % noise, 40 seeds, rates from
``1e-3`` and from ``1e-5`` to 1): relative noise detected in 35 and 34 fits of 40, one
false alarm in 80 fits with noise of one size.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from rheoframe.fit.problem import FitProblem
from rheoframe.fit.report import FitResult

__all__ = ["fit", "start_points", "residual_growth", "leverages", "GROWTH_SLOPE", "GROWTH_T",
           "GROWTH_SPAN"]

GROWTH_SLOPE = 0.3     # log|r| vs log|fit| slope above which residuals grow with the signal
GROWTH_T = 2.0         # ... with at least this many standard errors above 0
GROWTH_SPAN = 10.0     # ... over at least this ratio max|fit| / min|fit|
_GROWTH_POINTS = 6
_EXACT = 1e-6          # rms residual / rms fit below which residuals are integration error


def residual_growth(fitted: np.ndarray, residuals: np.ndarray,
                    leverage: np.ndarray | None = None) -> tuple[float, float] | None:
    """Slope and its standard error of ``log |residual|`` against ``log |fitted|``.

    Parameters
    ----------
    fitted, residuals : ndarray, shape (m,)
        Model values and unweighted residuals ``model - data`` of one column.
    leverage : ndarray, shape (m,), optional
        Leverages ``h_ii`` of the points (:func:`leverages`): the residuals are then
        studentized, ``r_i / sqrt(1 - h_ii)``, and points with ``h_ii`` = 1 left out.

    Returns
    -------
    (float, float) or None
        ``(slope, standard error)`` by least squares over the points where both are
        nonzero; ``None`` where fewer than 6 such points, ``|fitted|`` spans less than a
        decade, or the residuals are at the level of the integration error (exact data).
    """
    fitted, residuals = np.abs(fitted), np.abs(residuals)
    if np.sqrt(np.mean(residuals**2)) <= _EXACT * np.sqrt(np.mean(fitted**2)):
        return None
    if leverage is not None:
        free = 1.0 - np.asarray(leverage, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            residuals = np.where(free > 1e-9, residuals / np.sqrt(free), np.nan)
    use = (fitted > 0) & (residuals > 0) & np.isfinite(fitted) & np.isfinite(residuals)
    if use.sum() < _GROWTH_POINTS or fitted[use].max() < GROWTH_SPAN * fitted[use].min():
        return None
    x, y = np.log(fitted[use]), np.log(residuals[use])
    x, y = x - x.mean(), y - y.mean()
    slope = float(x @ y / (x @ x))
    rest = y - slope * x
    return slope, float(np.sqrt(rest @ rest / (x.size - 2) / (x @ x)))


def leverages(J: np.ndarray) -> np.ndarray:
    """Leverages ``h_ii`` (diagonal of the hat matrix ``J (J^T J)^+ J^T``), shape ``(n,)``.

    Parameters
    ----------
    J : ndarray, shape (n, k)
        Jacobian of the residuals at the optimum; directions with singular value below
        ``1e-6`` of the largest (degenerate) are left out.
    """
    U, s, _ = np.linalg.svd(J, full_matrices=False)
    keep = s > 1e-6 * s[0] if s.size and s[0] > 0 else np.zeros(s.size, dtype=bool)
    return np.sum(U[:, keep] ** 2, axis=1)


def _relative_noise_warnings(problem: FitProblem, r: np.ndarray, J: np.ndarray) -> list[str]:
    """One warning per column whose unweighted residuals grow with the signal."""
    h = leverages(J)
    parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    i = 0
    for d in problem.datasets:
        for name, obs in d.observed.items():
            cut = slice(i, i + d.x.size)
            i += d.x.size
            parts.setdefault(name, []).append((obs + r[cut], r[cut], h[cut]))
    notes = []
    for name, pieces in parts.items():
        y, res, lev = (np.concatenate(p) for p in zip(*pieces, strict=True))
        found = residual_growth(y, res, lev)
        if found is None or not (found[0] > GROWTH_SLOPE and found[0] > GROWTH_T * found[1]):
            continue
        y = np.abs(y[y != 0])
        notes.append(f"{name}: the residuals grow with the signal (|residual| ~ |fit|^"
                     f"{found[0]:.2f} +/- {found[1]:.2f} over {np.log10(y.max() / y.min()):.1f}"
                     f" decades): the noise looks relative, and unit weights then give "
                     f"errors too small; give relative errors ({name}_error columns, or "
                     f"relative_error = <fraction> for the data set)")
    return notes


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

    Returns
    -------
    FitResult
        With ``success = False`` (and the solver's ``message``) where the best start did
        not converge, e.g. at ``max_nfev``.  Each of its :attr:`~FitResult.warnings`
        (fewer points than parameters, residuals growing with the signal, ...) is also
        issued as a ``UserWarning``.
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
    notes = [] if weighted else _relative_noise_warnings(problem, r, np.asarray(J))
    result = FitResult.from_jacobian(
        problem.vary, best.x, np.asarray(J), r, weighted=weighted, scaled=scale, split=split,
        at_bounds=at_bounds, fixed=fixed, success=bool(best.success),
        message=str(best.message), nfev=nfev, starts=costs,
        wall_time=time.perf_counter() - clock, model=problem.model.__name__,
        datasets=[d.describe() for d in problem.datasets], failures=problem.failures,
        warnings=notes, problem=problem)
    for note in result.warnings:
        warnings.warn(note, UserWarning, stacklevel=2)
    return result
