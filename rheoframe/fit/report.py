"""What a fit reports: values, standard errors, covariance, correlations, chi-square,
residuals and flags for degenerate parameter directions.

Errors come from the linearised model at the optimum, ``cov = (J^T J)^-1`` with ``J`` the
Jacobian of the weighted residuals.  With standard errors in the data the covariance is
used as is (absolute errors, as ``curve_fit(absolute_sigma=True)``); without them it is
scaled by the reduced chi-square (as lmfit and ``curve_fit`` do by default).  Directions in
parameter space along which the data barely constrain the fit are found from the singular
values ``s`` of ``J`` (``k`` of them, zeros included when there are fewer points than
parameters): a direction with ``s_i / s_max < 1e-6`` is *degenerate* and every parameter
with weight in it has an infinite error (``null`` in JSON); the correlation of such a
parameter with any other is undefined (``nan``, ``null`` in JSON); any pair of parameters
with ``|correlation| > 0.95`` is reported as strongly correlated.

**Unidentifiable fits.**  With fewer fitted values than varied parameters (``dof < 0``) the
data cannot determine the parameters at all: every parameter gets an infinite error, every
correlation is undefined, and :attr:`FitResult.warnings` says so (``rheoframe fit``
refuses such a fit before running it).  Without errors in the data and with ``dof = 0``,
the scatter cannot be estimated: the errors are ``nan`` (unknown).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FitResult", "DEGENERATE_RATIO", "CORRELATED"]

DEGENERATE_RATIO = 1e-6
CORRELATED = 0.95


def _number(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _correlation(cov: np.ndarray, err: np.ndarray) -> np.ndarray:
    """``cov_ij / (err_i err_j)``; ``nan`` (undefined) wherever either error is not finite
    (a parameter in a degenerate direction, or an unknown error); 1 on the diagonal.
    """
    known = np.isfinite(err) & (err > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = cov / np.outer(err, err)
    corr = np.where(np.outer(known, known) & np.isfinite(corr), corr, np.nan)
    np.fill_diagonal(corr, 1.0)
    return corr


@dataclass
class FitResult:
    """The outcome of :func:`~rheoframe.fit.fit`.

    Attributes
    ----------
    names : list of str
        Varied parameters, in order.
    values, errors : ndarray, shape (k,)
        Best-fit values and standard errors (``inf`` along degenerate directions).
    covariance, correlation : ndarray, shape (k, k)
    chi2, reduced_chi2 : float
        Sum of squared weighted residuals; divided by ``dof``.
    dof, n_points : int
        Degrees of freedom ``n_points - k``; number of fitted values.
    residuals : list of dict of str to ndarray
        Per data set, per column: ``(model - data) / error`` (unit errors when unweighted).
    singular_values : ndarray, shape (k,)
        Of the weighted Jacobian at the optimum.
    degenerate : list of dict
        Each degenerate direction: ``{"singular_value_ratio": r, "direction": {name: v}}``.
    correlated : list of tuple
        ``(name_a, name_b, correlation)`` for ``|correlation| > 0.95``.
    at_bounds : list of str
        Parameters that ended on a bound (their errors are not meaningful).
    fixed : list of dict
        Per data set, every parameter not varied, with its value.
    weighted : bool
        Whether the data carried standard errors.
    covariance_scaled : bool
        Whether the covariance was multiplied by the reduced chi-square.
    success : bool, message : str, nfev : int, starts : list of float
        Solver status, function evaluations, and the final cost of each start.
    warnings : list of str
        What the report's ``[[Warnings]]`` says beyond the flags above: an unidentifiable
        fit (``dof < 0``), errors that cannot be estimated, residuals that grow with the
        signal (relative noise fitted with unit weights).
    problem : FitProblem or None
        The problem fitted (for :meth:`plot`); not saved.
    """

    names: list[str]
    values: np.ndarray
    errors: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    chi2: float
    dof: int
    n_points: int
    residuals: list[dict[str, np.ndarray]]
    singular_values: np.ndarray
    degenerate: list[dict]
    correlated: list[tuple]
    at_bounds: list[str]
    fixed: list[dict]
    weighted: bool
    success: bool
    message: str
    nfev: int
    starts: list[float] = field(default_factory=list)
    wall_time: float = float("nan")
    model: str = ""
    datasets: list[dict] = field(default_factory=list)
    failures: int = 0
    covariance_scaled: bool = False
    warnings: list[str] = field(default_factory=list)
    problem: Any = field(default=None, repr=False, compare=False)

    @property
    def reduced_chi2(self) -> float:
        """``chi2 / dof`` (nan when ``dof = 0``)."""
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    @property
    def parameters(self) -> dict[str, float]:
        """Best-fit values by name."""
        return dict(zip(self.names, self.values.tolist(), strict=True))

    def __getitem__(self, name: str) -> tuple[float, float]:
        """``(value, error)`` of parameter ``name``."""
        i = self.names.index(name)
        return float(self.values[i]), float(self.errors[i])

    @classmethod
    def from_jacobian(cls, names, values, J, r, *, weighted: bool, split, scaled=None,
                      **kwargs):
        """Build the report from the weighted Jacobian ``J`` and residuals ``r`` at the
        optimum; ``split(r)`` cuts ``r`` into per-data-set, per-column pieces; ``scaled``
        (default: not ``weighted``) multiplies the covariance by the reduced chi-square.
        """
        n, k = J.shape
        dof = n - k
        chi2 = float(r @ r)
        # full V: with n < k the k - n directions J does not see have singular value 0
        _, s, vt = np.linalg.svd(J, full_matrices=True)
        s = np.concatenate([s, np.zeros(k - s.size)])
        smax = s[0] if s.size and s[0] > 0 else 1.0
        good = s > DEGENERATE_RATIO * smax
        inv = np.where(good, 1.0 / np.where(good, s, 1.0) ** 2, 0.0)
        cov = (vt.T * inv) @ vt
        cov = 0.5 * (cov + cov.T)
        scaled = (not weighted) if scaled is None else scaled
        notes = list(kwargs.pop("warnings", []))
        if scaled and dof > 0:
            cov = cov * (chi2 / dof)
        elif scaled and dof == 0:
            cov = np.full_like(cov, np.nan)
            notes.append("dof = 0: the scatter cannot be estimated, so the errors are "
                         "unknown (nan); give standard errors or more data")
        err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        degenerate = []
        for i in np.flatnonzero(~good):
            direction = vt[i]
            degenerate.append({"singular_value_ratio": float(s[i] / smax),
                               "direction": dict(zip(names, direction.round(6).tolist(),
                                                     strict=True))})
            err = np.where(np.abs(direction) > 1e-3, np.inf, err)
        if dof < 0:
            err = np.full(k, np.inf)
            cov = np.where(np.eye(k, dtype=bool), np.inf, np.nan)
            notes.insert(0, f"{n} fitted value(s) for {k} varied parameters (dof = {dof}): "
                            f"the data cannot determine the parameters; every error is "
                            f"infinite")
        corr = _correlation(cov, err)
        correlated = [(names[i], names[j], float(corr[i, j]))
                      for i in range(k) for j in range(i + 1, k)
                      if np.isfinite(corr[i, j]) and abs(corr[i, j]) > CORRELATED]
        return cls(list(names), np.asarray(values, float), err, cov, corr, chi2, dof, n,
                   split(r), s, degenerate, correlated, weighted=weighted,
                   covariance_scaled=bool(scaled), warnings=notes, **kwargs)

    def plot(self, dataset: int | str = 0):
        """The figure ``rheoframe fit`` writes for one data set: per observed column, the
        data with their errors and the fitted curve (top), the residuals (bottom); axes
        labelled with their units.

        Parameters
        ----------
        dataset : int or str
            Index of the data set in the fit, or its label.

        Returns
        -------
        matplotlib.figure.Figure
            Not registered with pyplot; ``fig.savefig(path, dpi=300)`` writes it as
            ``rheoframe fit`` does.

        Raises
        ------
        ValueError
            If the result holds no problem (it was not made by :func:`~rheoframe.fit.fit`)
            or no data set has that index or label.
        """
        from rheoframe.fit.output import fit_figure

        if self.problem is None:
            raise ValueError("this FitResult holds no FitProblem (it was not made by "
                             "rheoframe.fit.fit): use rheoframe.fit.output.fit_figure("
                             "problem, result, index)")
        labels = [d.label for d in self.problem.datasets]
        if isinstance(dataset, str):
            if dataset not in labels:
                raise ValueError(f"no data set labelled {dataset!r}; labels: {labels}")
            index = labels.index(dataset)
        elif isinstance(dataset, int | np.integer) and -len(labels) <= dataset < len(labels):
            index = int(dataset) % len(labels)
        else:
            raise ValueError(f"dataset = {dataset!r} must be a label or an index "
                             f"0 <= dataset < {len(labels)}")
        return fit_figure(self.problem, self, index)

    # --- output ------------------------------------------------------------------------

    def _errors_from(self) -> str:
        if not self.weighted:
            return "scatter (covariance scaled by reduced chi2)"
        return "data, scaled by reduced chi2" if self.covariance_scaled else "data"

    def to_dict(self) -> dict:
        """The ``parameters.json`` content.

        Exactly::

            {"parameters": {name: {"value": v, "error": e}}, "correlation": {a: {b: r}},
             "reduced_chi2": x, "dof": n, "n_points": m}

        (non-finite numbers as ``null``), and when the solver did not converge also
        ``"success": false, "message": <the solver's reason>``.
        """
        out: dict[str, Any] = {
            "parameters": {n: {"value": float(v), "error": _number(e)}
                           for n, v, e in zip(self.names, self.values, self.errors,
                                              strict=True)},
            "correlation": {a: {b: _number(self.correlation[i, j])
                                for j, b in enumerate(self.names)}
                            for i, a in enumerate(self.names)},
            "reduced_chi2": _number(self.reduced_chi2),
            "dof": int(self.dof),
            "n_points": int(self.n_points),
        }
        if not self.success:
            out.update(success=False, message=self.message)
        return out

    def details(self) -> dict:
        """Everything else, as plain JSON: flags, fixed parameters, solver status."""
        return {
            "model": self.model,
            "chi2": self.chi2,
            "weighted": self.weighted,
            "errors_from": self._errors_from(),
            "covariance": [[_number(c) for c in row] for row in self.covariance],
            "singular_values": self.singular_values.tolist(),
            "degenerate": self.degenerate,
            "strongly_correlated": [list(c) for c in self.correlated],
            "at_bounds": self.at_bounds,
            "fixed": self.fixed,
            "datasets": self.datasets,
            "success": self.success,
            "message": self.message,
            "nfev": self.nfev,
            "starts": self.starts,
            "failed_evaluations": self.failures,
            "wall_time_s": self.wall_time,
            "warnings": self.warnings,
        }

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON to ``path``; returns it."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    def _correlation_text(self, i: int, j: int) -> str:
        """A correlation as printed: the number, or why it is undefined."""
        c = self.correlation[i, j]
        if np.isfinite(c):
            return f"{c:+.4f}"
        infinite = [self.names[m] for m in (i, j) if np.isinf(self.errors[m])]
        if self.dof < 0:
            return "undefined (fewer points than parameters)"
        if infinite:
            return f"undefined ({' and '.join(infinite)} in a degenerate direction)"
        return "undefined (unknown errors)"

    def report(self) -> str:
        """A human-readable report (parameters, correlations, fit statistics, flags)."""
        lines = [f"[[Fit: {self.model}]]",
                 f"    data sets     = {len(self.residuals)}",
                 f"    n_points      = {self.n_points}",
                 f"    dof           = {self.dof}",
                 f"    chi-square    = {self.chi2:.6g}",
                 f"    reduced chi2  = {self.reduced_chi2:.6g}",
                 f"    errors from   = {self._errors_from()}",
                 f"    success       = {self.success} ({self.message})",
                 f"    evaluations   = {self.nfev}, starts: "
                 + ", ".join(f"{c:.6g}" for c in self.starts),
                 f"    wall time     = {self.wall_time:.2f} s",
                 "[[Parameters]]"]
        width = max(len(n) for n in self.names)
        for n, v, e in zip(self.names, self.values, self.errors, strict=True):
            rel = f"({100 * e / abs(v):.2f}%)" if np.isfinite(e) and v != 0 else ""
            flag = "  at bound" if n in self.at_bounds else ""
            lines.append(f"    {n:<{width}} = {v:.6g} +/- {e:.3g} {rel}{flag}")
        if len(self.names) > 1:
            lines.append("[[Correlations]]")
            for i, a in enumerate(self.names):
                for j in range(i + 1, len(self.names)):
                    lines.append(f"    C({a}, {self.names[j]}) = "
                                 f"{self._correlation_text(i, j)}")
        if (self.degenerate or self.correlated or self.at_bounds or self.failures
                or self.warnings or not self.success):
            lines.append("[[Warnings]]")
            if not self.success:
                lines.append(f"    the fit did not converge ({self.message}): the values "
                             f"are not an optimum and their errors are not meaningful")
            for note in self.warnings:
                lines.append(f"    {note}")
            for d in self.degenerate:
                combo = " ".join(f"{v:+.3f}*{n}" for n, v in d["direction"].items()
                                 if abs(v) > 1e-3)
                lines.append(f"    degenerate direction (s/s_max = "
                             f"{d['singular_value_ratio']:.2e}): {combo}")
            for a, b, c in self.correlated:
                lines.append(f"    strongly correlated: {a}, {b} ({c:+.4f})")
            for n in self.at_bounds:
                lines.append(f"    {n} ended on a bound; its error is not meaningful")
            if self.failures:
                lines.append(f"    {self.failures} trial evaluations failed to integrate")
        lines.append("[[Fixed]]")
        for d in self.fixed:
            lines.append(f"    {d['label']}: " + ", ".join(f"{k}={v:g}" for k, v in
                                                      d["values"].items()))
        return "\n".join(lines) + "\n"
