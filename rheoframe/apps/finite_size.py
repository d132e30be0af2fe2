"""The finite-size study of ``rheoframe paper``: one record per (tiling size, vertex protocol)
fitted, gathered into ``docs/paper/finite_size.json``, and the fitted parameters plotted
against ``1 / sqrt(N_c)`` beside the paper's values.

``python -m rheoframe.apps.finite_size OUT [OUT ...] --json FILE --plot FILE`` reads the
output directories of ``rheoframe paper`` runs (``paper.json``, ``parameters.json``,
``fits/*_residuals.csv``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

__all__ = ["entry", "misfit", "write_study", "plot_study", "main"]

_OBSERVABLES = ("shear_stress", "orientation_xy", "perimeter")


def misfit(fits: str | Path) -> dict:
    """Where the chi-square comes from: its shares by observable, by kind of curve
    (``startup``/``flow``) and by ``p0``, from the normalised residuals
    ``(fit - data) / error`` of every ``*_residuals.csv``.

    Returns
    -------
    dict
        ``chi2`` (the total) and ``by_observable``, ``by_curve``, ``by_p0``: fractions of it;
        ``per_point``: the mean squared residual of each kind of curve and observable (a
        startup curve has ~30 times the points of a flow curve, so shares alone hide where
        the fit is worst per point).
    """
    import pandas as pd

    parts: dict[tuple[str, str, float], float] = {}
    counts: dict[tuple[str, str], int] = {}
    for path in sorted(Path(fits).glob("*_residuals.csv")):
        kind, p0 = path.name.split("_residuals")[0].split("_p0=")
        frame = pd.read_csv(path)
        for name in _OBSERVABLES:
            if f"{name}_residual" in frame:
                parts[kind, name, float(p0)] = float(np.sum(frame[f"{name}_residual"] ** 2))
                counts[kind, name] = counts.get((kind, name), 0) + len(frame)
    total = sum(parts.values())

    def share(index: int) -> dict:
        out: dict = {}
        for key, value in parts.items():
            out[key[index]] = out.get(key[index], 0.0) + value / total
        return {str(k): round(v, 4) for k, v in sorted(out.items())}

    per_point = {f"{kind} {name}": round(sum(v for k, v in parts.items()
                                              if k[:2] == (kind, name)) / n, 3)
                 for (kind, name), n in sorted(counts.items())}
    return {"chi2": total, "by_curve": share(0), "by_observable": share(1),
            "by_p0": share(2), "per_point": per_point}


def entry(out: str | Path) -> dict:
    """The ``finite_size.json`` record of one ``rheoframe paper`` output directory.

    Keys: ``n_cells``, ``seeds``, ``p0``, ``rates`` (with the startup rate),
    ``startup_rate`` (the rate of the startup curves), ``strain``,
    ``t1_rule``, ``scheme``, ``cpu_hours`` (``None`` for a subset of another run's data),
    ``grid`` (:func:`grid_label`), ``parameters`` (``{name: {value, error}}``, the
    fixed ``tau0`` left out), ``reduced_chi2``, ``dof``, ``n_points``, ``rigidity_transition``
    and ``misfit`` (:func:`misfit`, with ``rest_states_chi2``: the part of the fit's
    chi-square from the rest-state points, which have no residual file); ``subset_of``
    where the data are a subset of another run's (:func:`~.paper_data.subset_data`).
    """
    out = Path(out)
    summary = json.loads((out / "paper.json").read_text())
    fitted = json.loads((out / "parameters.json").read_text())
    settings = summary["settings"]
    extra = settings.get("extra", {})
    rates = sorted({*map(float, settings["rates"]), float(settings["startup_rate"])})
    cost = summary.get("cost") or {}
    where = misfit(out / "fits")
    where["rest_states_chi2"] = fitted["reduced_chi2"] * fitted["dof"] - where["chi2"]
    parameters = {name: {"value": p["value"], "error": p["error"]}
                  for name, p in fitted["parameters"].items() if not p.get("fixed", False)
                  and p.get("error") is not None}
    record = {"n_cells": settings["cells"], "seeds": settings["seeds"],
              "p0": list(settings["p0s"]), "rates": rates,
              "startup_rate": float(settings["startup_rate"]), "strain": settings["strain"],
              "t1_rule": extra.get("t1_rule", "energy"), "scheme": extra.get("scheme", "rkc"),
              "cpu_hours": None if cost.get("cpu_hours") is None
              else round(float(cost["cpu_hours"]), 3),
              "grid": grid_label(settings),
              "parameters": parameters, "reduced_chi2": fitted["reduced_chi2"],
              "dof": fitted["dof"], "n_points": fitted["n_points"],
              "rigidity_transition": summary["rigidity_transition"],
              "misfit": where}
    if "subset_of" in cost:
        record["subset_of"] = cost["subset_of"]
    return record


def grid_label(settings: dict) -> str:
    """``"paper"`` for the paper's grid (its 11 ``p0``, its 7 rates, strain 10, 3 seeds or
    more), else what the grid holds, e.g. ``"6 p0 x 5 rates, strain 10"``, with
    ``", startup at 0.003"`` where the startup curves are not at the paper's ``1e-3``: fits
    on different grids are different measurements, and are not joined in a plot.
    """
    from rheoframe.apps.paper import PAPER_P0S, PAPER_RATES

    rates = {*map(float, settings["rates"]), float(settings["startup_rate"])}
    if (tuple(settings["p0s"]) == PAPER_P0S and settings["seeds"] >= 3
            and rates == set(PAPER_RATES) and settings["strain"] == 10.0):
        return "paper"
    n = len(rates)
    startup = float(settings["startup_rate"])
    return (f"{len(settings['p0s'])} p0 x {n} rate{'s' * (n > 1)}, strain "
            f"{settings['strain']:g}" + (f", startup at {startup:g}" if startup != 1e-3 else ""))


def write_study(entries: list[dict], path: str | Path) -> Path:
    """``{"runs": entries}`` sorted by size and protocol, as JSON at ``path``."""
    runs = sorted(entries, key=lambda e: (e["n_cells"], e["t1_rule"], e["scheme"],
                                          e.get("grid", "paper") != "paper", e.get("grid")))
    path = Path(path)
    path.write_text(json.dumps({"runs": runs}, indent=1) + "\n")
    return path


def plot_study(entries: list[dict], path: str | Path) -> Path:
    """Each fitted parameter against ``1 / sqrt(N_c)`` (error bars), the paper's value as a
    dashed line, one marker and line per vertex protocol and grid, the legend below the
    panels; ``tau_p`` on a log axis (fits without flow curves put it 10-50 times higher);
    300 dpi.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from rheoframe.apps.figures import DEFAULT_DPI
    from rheoframe.apps.paper import PAPER_VALUES

    names = ["p0_star", "alpha", "beta", "tau_p", "C", "orientation_scale"]
    fig, axes = plt.subplots(2, 3, figsize=(9, 5.5), sharex=True)
    protocols = sorted({(e["t1_rule"], e["scheme"], e.get("grid", "paper")) for e in entries})
    markers = dict(zip(protocols, "osD^v<>p", strict=False))
    for ax, name in zip(axes.flat, names, strict=True):
        for protocol in protocols:
            rows = sorted((e for e in entries
                           if (e["t1_rule"], e["scheme"], e.get("grid", "paper")) == protocol
                           and name in e["parameters"]), key=lambda e: e["n_cells"])
            x = [1 / np.sqrt(e["n_cells"]) for e in rows]
            y = [e["parameters"][name]["value"] for e in rows]
            dy = [e["parameters"][name]["error"] for e in rows]
            ax.errorbar(x, y, yerr=dy, marker=markers[protocol], ls="-", capsize=3,
                        label=f"T1 {protocol[0]}, {protocol[1]}; "
                              + ("the paper's grid" if protocol[2] == "paper" else protocol[2]))
        if name in PAPER_VALUES:
            ax.axhline(PAPER_VALUES[name], color="k", ls="--", lw=1, label="paper (4096)")
        ax.set_title(name, fontsize=9)
        ax.set_xlim(left=0)
        if name == "tau_p":
            ax.set_yscale("log")
    for ax in axes[-1]:
        ax.set_xlabel(r"$1/\sqrt{N_c}$")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.suptitle("fitted continuum parameters against tiling size", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.04 + 0.03 * ((len(labels) + 1) // 2), 1.0, 1.0))
    path = Path(path)
    fig.savefig(path, dpi=DEFAULT_DPI)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m rheoframe.apps.finite_size OUT [OUT ...] --json FILE [--plot FILE]``."""
    parser = argparse.ArgumentParser(prog="python -m rheoframe.apps.finite_size",
                                     description="gather rheoframe paper runs into the "
                                                 "finite-size study")
    parser.add_argument("outs", nargs="+", help="output directories of rheoframe paper")
    parser.add_argument("--json", required=True, help="the study's JSON file")
    parser.add_argument("--plot", help="PNG of the parameters against 1/sqrt(N_c)")
    args = parser.parse_args(argv)
    entries = [entry(out) for out in args.outs]
    write_study(entries, args.json)
    if args.plot:
        plot_study(entries, args.plot)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
