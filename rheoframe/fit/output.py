"""Writing a fit: ``parameters.json``, a text report, fitted curves as CSV, one figure per
data set (data with error bars, the fitted curve, normalised residuals).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from .dataset import Dataset
from .problem import FitProblem
from .report import FitResult

__all__ = ["dense_x", "write_outputs", "plot_dataset"]

_LOG_AXES = ("rate", "frequency", "amplitude")


def dense_x(dataset: Dataset, n: int = 300) -> np.ndarray:
    """A fine grid spanning the data's x range, for drawing the fitted curve.

    Startups: uniform from 0 (so the protocol runs on its own grid); rates, frequencies
    and amplitudes: log-spaced; relaxation times: the data's own grid.
    """
    x = dataset.x
    if dataset.x_name in _LOG_AXES and x[0] > 0:
        return np.geomspace(x[0], x[-1], n)
    if dataset.protocol in ("Startup", "PlanarExtension") and x[0] >= 0:
        return np.linspace(0.0, x[-1], n)
    return x


def _theta(problem: FitProblem, result: FitResult) -> np.ndarray:
    """The problem's varied parameters, by name, from a result (which may list more)."""
    values = result.parameters
    return np.array([values[n] for n in problem.vary])


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", label).strip("_") or "data"


def _labels(problem: FitProblem) -> list[str]:
    out: list[str] = []
    seen: dict[str, int] = {}
    for d in problem.datasets:
        s = _slug(str(d.label))   # labelled on load
        seen[s] = seen.get(s, 0) + 1
        out.append(s if seen[s] == 1 else f"{s}_{seen[s]}")
    return out


def plot_dataset(problem: FitProblem, result: FitResult, index: int, path: str | Path,
                 curve: dict | None = None) -> Path:
    """One figure for data set ``index``: per column, data +- error and the fit (top),
    residuals in units of the error (bottom).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    d = problem.datasets[index]
    theta = _theta(problem, result)
    if curve is None:
        xs = dense_x(d)
        curve = {"x": xs, **problem.predict(theta, d, xs)}
    names = list(d.observed)
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 4.6), squeeze=False,
                             sharex="col", gridspec_kw={"height_ratios": [3, 1]})
    for j, name in enumerate(names):
        top, bottom = axes[0, j], axes[1, j]
        err = d.errors.get(name)
        top.errorbar(d.x, d.observed[name], yerr=err, fmt="o", ms=3, color="0.35",
                     ecolor="0.7", elinewidth=0.8, label="data", zorder=1)
        top.plot(curve["x"], curve[name], color="C3", lw=1.6, label="fit", zorder=2)
        top.set_ylabel(name.replace("_", " "))
        res = result.residuals[index][name]
        bottom.axhline(0.0, color="0.5", lw=0.8)
        bottom.plot(d.x, res, "o", ms=2.5, color="C0")
        bottom.set_ylabel("residual / error" if err is not None else "residual")
        bottom.set_xlabel(d.x_name)
        if d.x_name in _LOG_AXES and d.x[0] > 0:
            bottom.set_xscale("log")
            y = d.observed[name]
            if np.all(y > 0) and y.max() > 10 * y.min():
                top.set_yscale("log")
        if j == 0:
            top.legend(frameon=False, fontsize=8)
    fixed = ", ".join(f"{k}={v:g}" for k, v in d.fixed.items())
    fig.suptitle(f"{d.label}: {d.protocol}" + (f" ({fixed})" if fixed else "")
                 + f"\nreduced chi2 = {result.reduced_chi2:.3g} (joint fit)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_outputs(problem: FitProblem, result: FitResult, out: str | Path, *,
                  figures: bool = True) -> dict[str, list[Path]]:
    """Write every output of a fit into directory ``out`` (created).

    Files: ``parameters.json`` (:meth:`FitResult.to_dict`), ``report.txt``,
    ``fit_details.json``, and per data set ``<label>_fit.csv`` (the fitted curve on a fine
    grid), ``<label>_residuals.csv`` (x, data, error, fit, residual per column) and
    ``<label>.png``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {"json": [result.save(out / "parameters.json")]}
    report = out / "report.txt"
    report.write_text(result.report())
    details = out / "fit_details.json"
    details.write_text(json.dumps(result.details(), indent=2, default=float) + "\n")
    written["report"] = [report, details]
    written["csv"], written["figures"] = [], []
    theta = _theta(problem, result)
    for i, (d, label) in enumerate(zip(problem.datasets, _labels(problem), strict=True)):
        xs = dense_x(d)
        dense = problem.predict(theta, d, xs)
        curve = {"x": xs, **dense}
        cols = {d.x_name: xs, **{n: dense[n] for n in d.observed}}
        path = out / f"{label}_fit.csv"
        _write_csv(path, cols)
        at_data = problem.predict(theta, d)
        rows = {d.x_name: d.x}
        for n in d.observed:
            rows[n] = d.observed[n]
            if n in d.errors:
                rows[n + "_error"] = d.errors[n]
            rows[n + "_fit"] = at_data[n]
            rows[n + "_residual"] = result.residuals[i][n]
        path2 = out / f"{label}_residuals.csv"
        _write_csv(path2, rows)
        written["csv"] += [path, path2]
        if figures:
            written["figures"].append(plot_dataset(problem, result, i, out / f"{label}.png",
                                                   curve))
    return written


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    data = np.column_stack([np.asarray(v, dtype=float) for v in cols.values()])
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
