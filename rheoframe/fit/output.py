"""Writing a fit: ``parameters.json``, a text report, fitted curves as CSV, one figure per
data set (data with error bars, the fitted curve, normalised residuals).

The figures are those of :meth:`FitResult.plot <rheoframe.fit.FitResult.plot>`
(:func:`fit_figure`), written at the resolution of every figure rheoframe writes
(:data:`DEFAULT_DPI`, 300 dpi) with every axis labelled with its units
(:func:`axis_label`).  The units are the data's own: a fit measures the model's scales (the
modulus ``C``, the time ``tau0``) in them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from rheoframe.fit.dataset import Dataset
from rheoframe.fit.grid import is_relaxation
from rheoframe.fit.problem import FitProblem
from rheoframe.fit.report import FitResult

__all__ = ["dense_x", "write_outputs", "plot_dataset", "fit_figure", "axis_label", "LABELS",
           "DEFAULT_DPI"]

#: Raster resolution of every figure rheoframe writes (fits, the paper figures), dots per inch.
DEFAULT_DPI = 300

_LOG_AXES = ("rate", "frequency", "amplitude")

#: Axis label (mathtext) and unit of each column a fit figure draws, in the data's units.
LABELS = {
    "strain": (r"strain $\gamma$", "dimensionless"),
    "time": (r"time $t$", "time units"),
    "rate": (r"shear rate $\dot\gamma$", "1/time"),
    "frequency": (r"angular frequency $\omega$", "rad/time"),
    "amplitude": (r"strain amplitude $\gamma_0$", "dimensionless"),
    "shear_stress": (r"shear stress $\Sigma_{xy}$", "stress units"),
    "first_normal_stress_difference": (r"$N_1 = \Sigma_{xx} - \Sigma_{yy}$", "stress units"),
    "stress_xx": (r"stress $\Sigma_{xx}$", "stress units"),
    "stress_xy": (r"stress $\Sigma_{xy}$", "stress units"),
    "stress_yy": (r"stress $\Sigma_{yy}$", "stress units"),
    "perimeter": (r"cell perimeter $p$", "dimensionless"),
    "orientation_xx": (r"orientation $\sigma_{xx}$", "dimensionless"),
    "orientation_xy": (r"orientation $\sigma_{xy}$", "dimensionless"),
    "orientation_yy": (r"orientation $\sigma_{yy}$", "dimensionless"),
    "storage_modulus": (r"storage modulus $G'$", "stress units"),
    "loss_modulus": (r"loss modulus $G''$", "stress units"),
    "relaxation_modulus": (r"relaxation modulus $G(t)$", "stress units"),
    "compliance": (r"creep compliance $J = \gamma / \Sigma_0$", "1/stress"),
}
#: Labels that differ in extensional protocols.
_EXTENSION = {"strain": (r"Hencky strain $\epsilon$", "dimensionless"),
              "rate": (r"extension rate $\dot\epsilon$", "1/time")}
#: Size of a fit figure per observed column, inches (the paper panels are 4.6 in wide).
FIGURE_SIZE = (4.6, 4.4)


def axis_label(name: str, protocol: str = "") -> tuple[str, str]:
    """Label and unit of column ``name`` in a fit figure.

    Parameters
    ----------
    name : str
        A column name (``shear_stress``, ``rate``, ...).
    protocol : str
        The data set's protocol (extensional protocols label strain and rate as Hencky
        strain and extension rate).

    Returns
    -------
    (str, str)
        The label (mathtext) and its unit (``"dimensionless"``, ``"stress units"``, ...);
        a column not in :data:`LABELS` is labelled by its name, in ``"units of the data"``.
    """
    if "Extension" in protocol and name in _EXTENSION:
        return _EXTENSION[name]
    return LABELS.get(name, (name.replace("_", " "), "units of the data"))


def _labelled(name: str, protocol: str) -> str:
    label, unit = axis_label(name, protocol)
    return f"{label} ({unit})"


def dense_x(dataset: Dataset, n: int = 300) -> np.ndarray:
    """A fine grid spanning the data's x range, for drawing the fitted curve.

    Startups: uniform from 0 (so the protocol runs on its own grid); rates, frequencies
    and amplitudes: log-spaced; relaxation and creep times: log-spaced from the first
    positive time where the data span two decades or more, else uniform (``t = 0`` kept
    where the data have it).
    """
    x = dataset.x
    if dataset.x_name in _LOG_AXES and x[0] > 0:
        return np.geomspace(x[0], x[-1], n)
    relaxation = is_relaxation(dataset.protocol)
    if dataset.x_name in ("strain", "time") and not relaxation and x[0] >= 0:
        return np.linspace(0.0, x[-1], n)
    if relaxation:
        first = x[x > 0][0]
        if x[-1] >= 100 * first:
            grid = np.geomspace(first, x[-1], n)
            return np.concatenate([[0.0], grid]) if x[0] == 0 else grid
        return np.linspace(x[0], x[-1], n)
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


def _rc() -> dict:
    """Matplotlib settings of the fit figures: the paper figures' font sizes and lines."""
    return {"font.size": 8, "axes.labelsize": 8, "axes.titlesize": 8, "xtick.labelsize": 7,
            "ytick.labelsize": 7, "legend.fontsize": 7, "axes.linewidth": 0.6,
            "xtick.major.width": 0.6, "ytick.major.width": 0.6, "pdf.fonttype": 42,
            "svg.fonttype": "none"}


def _log_x(d: Dataset) -> bool:
    if d.x[0] <= 0:
        return False
    return d.x_name in _LOG_AXES or (is_relaxation(d.protocol) and d.x[-1] >= 100 * d.x[0])


def fit_figure(problem: FitProblem, result: FitResult, index: int,
               curve: dict | None = None):
    """The figure of data set ``index`` of a fit (what :meth:`FitResult.plot` returns).

    Per observed column: the data with their error bars and the fitted curve on a fine
    grid (:func:`dense_x`) on top, the residuals below (in units of the error when the data
    carry errors); every axis labelled with its units (:func:`axis_label`).

    Parameters
    ----------
    problem : FitProblem
        The problem fitted.
    result : FitResult
        Its result.
    index : int
        Which data set.
    curve : dict, optional
        The fitted curve, ``{"x": xs, column: values, ...}`` (default: computed).

    Returns
    -------
    matplotlib.figure.Figure
        At print size (:data:`FIGURE_SIZE` per column); not registered with pyplot.
    """
    import matplotlib as mpl
    from matplotlib.figure import Figure

    d = problem.datasets[index]
    if curve is None:
        xs = dense_x(d)
        curve = {"x": xs, **problem.predict(_theta(problem, result), d, xs)}
    names = list(d.observed)
    width, height = FIGURE_SIZE
    with mpl.rc_context(_rc()):
        fig = Figure(figsize=(width * len(names), height), layout="constrained")
        axes = fig.subplots(2, len(names), squeeze=False, sharex="col",
                            gridspec_kw={"height_ratios": [3, 1]})
        for j, name in enumerate(names):
            _draw_column(axes[0, j], axes[1, j], d, name, curve, result.residuals[index][name])
        fixed = ", ".join(f"{k}={v:g}" for k, v in d.fixed.items())
        fig.suptitle(f"{d.label}: {d.protocol}" + (f" ({fixed})" if fixed else "")
                     + f"; reduced chi2 = {result.reduced_chi2:.3g} (joint fit)")
    return fig


def _draw_column(top, bottom, d: Dataset, name: str, curve: dict, res: np.ndarray) -> None:
    """Data, fit and residuals of one column on a pair of axes."""
    err = d.errors.get(name)
    top.errorbar(d.x, d.observed[name], yerr=err, fmt="o", ms=3, color="0.35",
                 ecolor="0.7", elinewidth=0.8, label="data", zorder=1)
    top.plot(curve["x"], curve[name], color="C3", lw=1.4, label="fit", zorder=2)
    top.set_ylabel(_labelled(name, d.protocol))
    bottom.axhline(0.0, color="0.5", lw=0.8)
    bottom.plot(d.x, res, "o", ms=2.5, color="C0")
    unit = axis_label(name, d.protocol)[1]
    bottom.set_ylabel("residual / error\n(dimensionless)" if err is not None
                      else f"residual\n({unit})")
    bottom.set_xlabel(_labelled(d.x_name, d.protocol))
    if _log_x(d):
        bottom.set_xscale("log")
        y = d.observed[name]
        if np.all(y > 0) and y.max() > 10 * y.min():
            top.set_yscale("log")
    top.legend(frameon=False)


def plot_dataset(problem: FitProblem, result: FitResult, index: int, path: str | Path,
                 curve: dict | None = None, dpi: int | None = None) -> Path:
    """Write the figure of data set ``index`` (:func:`fit_figure`) to ``path``.

    Parameters
    ----------
    problem, result, index, curve
        As in :func:`fit_figure`.
    path : str or Path
        The image file (format from the suffix).
    dpi : int, optional
        Resolution (default: :data:`DEFAULT_DPI`).
    """
    import matplotlib as mpl

    fig = fit_figure(problem, result, index, curve)
    path = Path(path)
    opts = {"pil_kwargs": {"compress_level": 1}} if path.suffix.lower() == ".png" else {}
    with mpl.rc_context(_rc()):
        fig.savefig(path, dpi=DEFAULT_DPI if dpi is None else dpi, **opts)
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
