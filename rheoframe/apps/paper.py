"""``rheoframe paper``: the paper's loop closed -- vertex simulations, the continuum model
fitted to them, side by side.

1. **Vertex runs** through the sweep engine (:mod:`rheoframe.sweep`, resumable: rerun the
   same command after any kill): shear startup from rest for every target shape index
   ``p0``, seed and rate.  The startup at ``gd = 1e-3`` is Fig. 2 (left); the steady state
   of each run (after the transient found by pymbar's equilibration detection) gives the
   flow curves of Fig. 3 (left).
2. **Fit** of :class:`~rheoframe.models.TissueModel` to all of it, as the paper does:
   ``p0_star`` from the zero-shear rest states (the continuum rest state
   ``max(p0, p0*)`` fitted to the vertex rest shape index: the vertex model's rigidity
   transition), then ``alpha, beta, tau_p`` and the unit mapping (:mod:`.mapping`: the
   stress scale ``C``, ``orientation_scale``) jointly to the seed-averaged stress,
   orientation and perimeter of every startup and flow curve.  The time scale ``tau0`` is
   fixed at 1 (the vertex time unit ``zeta / kA``, the paper's choice) unless
   ``--vary-time-scale``; ``--joint-p0-star`` varies ``p0_star`` in the joint fit too.
3. **Outputs** in ``--out DIR``: ``parameters.json`` (the schema of ``rheoframe fit``),
   ``report.txt``, ``table.md`` (fitted against the paper's values and the vertex model's
   own rigidity transition), ``fig2_startup.png`` and ``fig3_flow_curves.png`` (vertex left,
   fitted continuum right, coloured by ``p0``), the per-curve fit figures and CSVs under
   ``fits/``, and the sweep store under ``store/``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from rheoframe.apps.palette import p0_colour
from rheoframe.fit.columns import result_columns
from rheoframe.fit.dataset import Dataset
from rheoframe.fit.problem import FitProblem
from rheoframe.fit.solve import fit

__all__ = ["PaperSettings", "PAPER_VALUES", "run_paper", "add_subparser", "p0_colour",
           "rest_state_transition", "fit_continuum",
           "steady_mean", "rigidity_transition"]

#: The paper's best-fit values (Appendix).
PAPER_VALUES = {"p0_star": 3.85, "alpha": 0.36, "beta": 2.0, "tau_p": 0.1}

#: The paper's target shape indices, 3.50, 3.55, ... 4.00.
PAPER_P0S: tuple = tuple(np.round(np.arange(3.5, 4.0001, 0.05), 2).tolist())
#: The paper's flow-curve rates.
PAPER_RATES: tuple = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)


@dataclass(frozen=True)
class PaperSettings:
    """What ``rheoframe paper`` runs.  The defaults are the paper's protocol (a cluster run:
    see ``docs/paper.md`` for cost estimates); :meth:`quick` is the 2-core version.

    Parameters
    ----------
    cells : int
        Cells per tiling ``N_c`` (the paper: 4096).
    seeds : int
        Tilings per ``(p0, rate)`` (seeds ``0 .. seeds - 1``).
    strain : float
        Strain of every startup run (the paper: 10).
    n : int
        Outputs per run.
    p0s : tuple of float
        Target shape indices (the paper: 3.50, 3.55, ... 4.00).
    rates : tuple of float
        Shear rates of the flow curves; ``startup_rate`` is added if missing.
    startup_rate : float
        Rate of the startup curves of Fig. 2 (the paper: 1e-3).
    orientation : str
        Vertex cell-shape-tensor normalisation compared with the continuum orientation
        (``"paper"``: ``(1/nu_c) sum l t t``, as written; see ``docs/vertex.md``).
    vary_time_scale : bool
        Fit ``tau0`` too (default: fixed at 1).
    joint_p0_star : bool
        Vary ``p0_star`` in the joint fit of the sheared runs (default: take it from the
        zero-shear rest states first, as the paper does; see :func:`fit_continuum`).
    error_floor : float
        Smallest data error, as a fraction of the observable's range over all startup (or
        all flow) curves; keeps points where two seeds agree by chance from dominating.
    """

    cells: int = 4096
    seeds: int = 3
    strain: float = 10.0
    n: int = 201
    p0s: tuple = PAPER_P0S
    rates: tuple = PAPER_RATES
    startup_rate: float = 1e-3
    orientation: str = "paper"
    vary_time_scale: bool = False
    joint_p0_star: bool = False
    error_floor: float = 0.02
    extra: dict = field(default_factory=dict)

    @classmethod
    def quick(cls, **changes) -> PaperSettings:
        """Small tilings, fewer p0 and rates, 2 seeds: <= 20 minutes on 2 cores."""
        base = cls(cells=64, seeds=2, strain=6.0, n=61,
                   p0s=(3.5, 3.6, 3.7, 3.8, 3.9, 4.0), rates=(1e-3, 1e-2, 1e-1))
        return replace(base, **changes)

    def __post_init__(self) -> None:
        """Check every setting, then build every vertex run's material and protocol once
        (:meth:`rheoframe.sweep.Sweep.validate`), so a bad setting is refused before any
        work starts (``--orientation foo`` failed only after every vertex run finished).
        """
        from rheoframe.models.vertex.observables import ORIENTATIONS
        from rheoframe.validation import Choice, Flag, Integer, Real

        Integer(16)("cells", self.cells)
        Integer(1)("seeds", self.seeds)
        Real(0.0)("strain", self.strain)
        Integer(20)("n", self.n)
        if not isinstance(self.p0s, tuple | list) or len(self.p0s) < 2:
            raise ValueError(f"p0s = {self.p0s!r}: give at least 2 values in (0, 10)")
        for p0 in self.p0s:
            Real(0.0, 10.0)("p0", p0)
        if not isinstance(self.rates, tuple | list) or not self.rates:
            raise ValueError(f"rates = {self.rates!r}: give at least one rate > 0")
        for rate in self.rates:
            Real(0.0)("rates", rate)
        Real(0.0)("startup_rate", self.startup_rate)
        Choice(tuple(sorted(ORIENTATIONS)))("orientation", self.orientation)
        Flag()("vary_time_scale", self.vary_time_scale)
        Flag()("joint_p0_star", self.joint_p0_star)
        Real(0.0, 1.0, closed="lower")("error_floor", self.error_floor)
        if not isinstance(self.extra, dict):
            raise TypeError(f"extra must be a dict of VertexModel settings, got {self.extra!r}")
        self.sweep().validate()

    @property
    def all_rates(self) -> list[float]:
        """The flow-curve rates with the startup rate, sorted."""
        return sorted({float(r) for r in (*self.rates, self.startup_rate)})

    def sweep(self):
        """The :class:`rheoframe.sweep.Sweep` of the vertex runs."""
        from rheoframe.sweep import Sweep

        return Sweep("VertexModel",
                     grid={"p0": [float(p) for p in self.p0s],
                           "seed": list(range(int(self.seeds))),
                           "protocol.rate": self.all_rates},
                     protocol={"name": "Startup", "rate": self.startup_rate,
                               "strain": float(self.strain), "n": int(self.n)},
                     settings={"n_cells": int(self.cells), **self.extra})


# --- analysis of the vertex runs --------------------------------------------------------

def steady_mean(series: np.ndarray) -> tuple[float, float, int]:
    """Mean of the steady part of a time series, its standard error and where it starts.

    The transient is removed by automated equilibration detection (Chodera 2016,
    ``pymbar.timeseries.detect_equilibration``, which maximises the number of effectively
    uncorrelated samples; candidate starts every ``n // 100`` samples; at most the first
    half is discarded).  The error is the larger of ``std / sqrt(N_eff)`` (pymbar's
    statistical inefficiency, which runs low on short series) and the standard error of 5
    block means of the rest.
    """
    import contextlib
    import io
    import logging
    import warnings

    logging.getLogger("pymbar").setLevel(logging.ERROR)   # its caveat on short series
    x = np.asarray(series, dtype=float)
    if np.ptp(x) == 0:
        return float(x[0]), 0.0, 0
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")     # pymbar's import banner and timescale caveat
        from pymbar import timeseries

        t0, g, _ = timeseries.detect_equilibration(x, nskip=max(1, x.size // 100))
    t0 = int(min(t0, x.size // 2))
    tail = x[t0:]
    n_eff = max(tail.size / max(float(g), 1.0), 1.0)
    err = tail.std(ddof=1) / np.sqrt(n_eff)
    if tail.size >= 10:
        blocks = np.array([b.mean() for b in np.array_split(tail, 5)])
        err = max(err, blocks.std(ddof=1) / np.sqrt(5))
    return float(tail.mean()), float(err), t0


def _orientation_column(cols: dict, name: str) -> np.ndarray:
    key = f"orientation_{name}_xy"
    if key in cols:
        return cols[key]
    if name == "paper" and "orientation_xy" in cols:
        return cols["orientation_xy"]
    raise ValueError(f"the vertex results have no orientation normalisation {name!r} "
                     f"(columns: {sorted(c for c in cols if c.startswith('orientation'))})")


def collect(store, settings: PaperSettings) -> dict:
    """Seed-averaged vertex data from the store.

    Returns ``{"startup": {p0: {"strain": x, col: (mean, sem)}}, "flow": {p0: {"rate": r,
    col: (mean, err)}}, "rest": {p0: (mean perimeter at rest, sem)}, "g0": {p0: ...}}``.
    """
    runs: dict[tuple, list[dict]] = {}
    for point, result in store.results():
        cols = result_columns(result)
        row = {"strain": cols["strain"], "shear_stress": cols["shear_stress"],
               "perimeter": cols["perimeter"],
               "orientation_xy": _orientation_column(cols, settings.orientation)}
        key = (round(float(point["p0"]), 6), float(point["protocol.rate"]))
        runs.setdefault(key, []).append(row)
    names = ("shear_stress", "perimeter", "orientation_xy")
    out: dict = {"startup": {}, "flow": {}, "rest": {}, "g0": {}}
    for (p0, rate), rows in sorted(runs.items()):
        k = len(rows)
        if rate == settings.startup_rate:
            cur = {"strain": rows[0]["strain"]}
            for c in names:
                stack = np.stack([r[c] for r in rows])
                sem = stack.std(axis=0, ddof=1) / np.sqrt(k) if k > 1 else np.zeros(
                    stack.shape[1])
                cur[c] = (stack.mean(axis=0), sem)
            out["startup"][p0] = cur
            rest = np.array([r["perimeter"][0] for r in rows])
            out["rest"][p0] = (float(rest.mean()), float(rest.std(ddof=1) / np.sqrt(k))
                               if k > 1 else 0.0)
            # initial modulus: slope of the stress over the first 2 % strain
            x = rows[0]["strain"]
            m = x <= max(0.02 * x[-1], x[min(3, x.size - 1)])
            out["g0"][p0] = float(np.mean([np.polyfit(x[m], r["shear_stress"][m], 1)[0]
                                           for r in rows]))
        flow = out["flow"].setdefault(p0, {"rate": [], **{c: ([], []) for c in names}})
        flow["rate"].append(rate)
        for c in names:
            means, errs = zip(*(steady_mean(r[c])[:2] for r in rows), strict=True)
            means = np.array(means)
            spread = means.std(ddof=1) / np.sqrt(k) if k > 1 else 0.0
            within = np.sqrt(np.sum(np.square(errs))) / k
            flow[c][0].append(float(means.mean()))
            flow[c][1].append(float(max(spread, within)))
    for flow in out["flow"].values():
        order = np.argsort(flow["rate"])
        flow["rate"] = np.asarray(flow["rate"])[order]
        for c in names:
            flow[c] = tuple(np.asarray(v)[order] for v in flow[c])
    return out


def rest_state_transition(data: dict, error_floor: float = 0.02) -> dict:
    """``p0*`` from the zero-shear rest states: the continuum model's rest state
    ``p = max(p0, p0*)`` fitted to the vertex rest-state shape index by weighted least
    squares (errors: the seeds' standard error, floored at ``error_floor`` times the range
    of the rest values, and at 1e-6).

    ``d p / d p0* = 1`` where ``p0 < p0*``, else 0, so the standard error is
    ``(sum_{p0 < p0*} 1 / e^2)^{-1/2}``, scaled by ``sqrt(chi2 / dof)`` when that exceeds 1.

    Returns
    -------
    dict
        ``value``, ``error``, ``chi2``, ``n_points``.
    """
    from scipy.optimize import minimize_scalar

    p0 = np.array(sorted(data["rest"]))
    rest = np.array([data["rest"][p][0] for p in p0])
    floor = max(error_floor * float(np.ptp(rest)), 1e-6)   # 1e-6: far below any simulation
    err = np.maximum([data["rest"][p][1] for p in p0], floor)

    def chi2(g: float) -> float:
        return float(np.sum(((rest - np.maximum(p0, g)) / err) ** 2))

    grid = np.linspace(p0.min() - 0.2, p0.max() + 0.2, 2001)
    g0 = grid[int(np.argmin([chi2(g) for g in grid]))]
    best = minimize_scalar(chi2, bounds=(g0 - 0.002, g0 + 0.002), method="bounded",
                           options={"xatol": 1e-7})
    value = float(best.x)
    below = p0 < value
    dof = max(p0.size - 1, 1)
    scale = max(1.0, best.fun / dof)
    error = float(np.sqrt(scale / np.sum(1.0 / err[below] ** 2))) if below.any() else np.inf
    return {"value": value, "error": error, "chi2": float(best.fun), "n_points": int(p0.size)}


def rigidity_transition(data: dict) -> dict:
    """The vertex model's zero-shear rigidity transition, two ways.

    - ``from_rest_shape``: :func:`rest_state_transition` (the vertex rest states follow the
      continuum's ``max(p0, p0*)``: a plateau on the solid side, ``p = p0`` on the liquid
      side);
    - ``from_modulus``: the zero of a straight line through the initial moduli
      ``dSigma/dgamma`` of the solid-side runs (``G0 > 10 %`` of the largest; at a finite
      rate and strain step, so it runs high).
    """
    out = {"from_rest_shape": rest_state_transition(data)["value"]}
    p0 = np.array(sorted(data["g0"]))
    g0 = np.array([data["g0"][p] for p in p0])
    solid = g0 > 0.1 * g0.max()
    if solid.sum() >= 2:
        slope, icpt = np.polyfit(p0[solid], g0[solid], 1)
        out["from_modulus"] = float(-icpt / slope) if slope < 0 else float("nan")
    return out


#: The observables of the vertex runs that the continuum model is fitted to.
OBSERVABLES = ("shear_stress", "orientation_xy", "perimeter")


def datasets(data: dict, settings: PaperSettings,
             observables: tuple[str, ...] = OBSERVABLES,
             kinds: tuple[str, ...] = ("startup", "flow")) -> list[Dataset]:
    """Startup and flow-curve :class:`Dataset` s at every ``p0`` (``p0`` fixed per set).

    ``observables`` picks the columns (a subset of :data:`OBSERVABLES`; each keeps the error
    floor it has with all of them) and ``kinds`` the curves (``"startup"``, ``"flow"``).
    """
    unknown = set(observables) - set(OBSERVABLES) or set(kinds) - {"startup", "flow"}
    if unknown or not observables or not kinds:
        raise ValueError(f"datasets: observables must be a non-empty subset of {OBSERVABLES} "
                         f"and kinds of ('startup', 'flow'); got {observables}, {kinds}")
    out = []
    names = OBSERVABLES

    # the floor is a fraction of each observable's range over all curves of its kind
    # (not of its size: the perimeter sits near 4 but varies by ~0.3)
    ranges = {}
    for kind in ("startup", "flow"):
        for c in names:
            values = np.concatenate([cur[c][0] for cur in data[kind].values()])
            ranges[kind, c] = max(float(np.ptp(values)), 1e-12)

    def errors(cur, kind):
        return {c: np.maximum(cur[c][1], settings.error_floor * ranges[kind, c])
                for c in observables}

    for p0, cur in data["startup"].items() if "startup" in kinds else ():
        x = cur["strain"]
        out.append(Dataset("Startup", "strain", x, {c: cur[c][0] for c in observables},
                           errors(cur, "startup"),
                           {"rate": settings.startup_rate}, {"p0": p0},
                           f"vertex startup p0={p0:g}", f"startup_p0={p0:.2f}"))
    for p0, cur in data["flow"].items() if "flow" in kinds else ():
        if len(cur["rate"]) < 2:
            continue
        out.append(Dataset("FlowCurve", "rate", cur["rate"], {c: cur[c][0] for c in observables},
                           errors(cur, "flow"), {}, {"p0": p0},
                           f"vertex flow curve p0={p0:g}", f"flow_p0={p0:.2f}"))
    return out


def fit_continuum(data: dict, settings: PaperSettings, starts: int = 3, *,
                  observables: tuple[str, ...] = OBSERVABLES,
                  kinds: tuple[str, ...] = ("startup", "flow"),
                  hold: dict[str, float] | None = None):
    """The fit of the continuum model to the vertex data; returns ``(problem, result)``.

    By default in two stages, as the paper does ("we set the value of p0* in our continuum
    model to that value found in our vertex model simulations"): ``p0*`` from the zero-shear
    rest states (:func:`rest_state_transition`), then ``alpha, beta, tau_p, C`` and
    ``orientation_scale`` jointly from every startup and flow curve with ``p0*`` fixed.  The
    result lists ``p0_star`` with its stage-one error (uncorrelated with the rest: separate
    data).  With ``settings.joint_p0_star`` all of them vary in one joint fit.

    ``observables`` and ``kinds`` restrict the data (:func:`datasets`; without
    ``orientation_xy`` the ``orientation_scale`` is not fitted), and ``hold`` fixes some of
    the varied parameters at given values (e.g. the paper's ``alpha, beta, tau_p``): the
    refits of :mod:`~rheoframe.apps.paper_variants`.
    """
    vary = ["alpha", "beta", "tau_p", "C"]
    if "orientation_xy" in observables:
        vary.append("orientation_scale")
    if settings.joint_p0_star:
        vary.insert(0, "p0_star")
    if settings.vary_time_scale:
        vary.append("tau0")
    hold = dict(hold or {})
    if not set(hold) <= set(vary):
        raise ValueError(f"fit_continuum: hold names parameters that are not fitted: "
                         f"{sorted(set(hold) - set(vary))} (fitted: {vary})")
    vary = [k for k in vary if k not in hold]
    ds = datasets(data, settings, observables, kinds)
    lowest = [cur["orientation_xy"][0][0] for cur in data["flow"].values()]
    scale0 = float(np.clip(np.median(lowest) * PAPER_VALUES["beta"], 0.01, 5))
    initial = {**PAPER_VALUES, "C": 1.0, "orientation_scale": scale0}
    bounds = {"p0_star": (3.5, 4.2), "alpha": (1e-3, 10.0), "beta": (0.1, 50.0),
              "tau_p": (1e-4, 10.0), "C": (1e-3, 100.0), "orientation_scale": (1e-3, 10.0),
              "tau0": (1e-3, 1e3)}
    fixed = ({} if settings.vary_time_scale else {"tau0": 1.0}) | hold
    stage1 = None
    if not settings.joint_p0_star:
        stage1 = rest_state_transition(data, settings.error_floor)
        fixed["p0_star"] = stage1["value"]
    problem = FitProblem("TissueModel", ds, vary, initial={k: initial[k] for k in vary
                                                           if k in initial},
                         bounds={k: bounds[k] for k in vary}, fixed=fixed)
    result = fit(problem, starts=starts, seed=0, scale_covariance=True)
    if stage1 is not None:
        result = _with_stage_one(result, stage1)
    return problem, result


def _with_stage_one(result, stage1: dict):
    """``result`` with ``p0_star`` from the rest-state fit prepended (zero covariance with
    the others, its points and chi2 added).
    """
    from dataclasses import replace as dc_replace

    k = len(result.names) + 1
    cov = np.zeros((k, k))
    cov[0, 0] = stage1["error"] ** 2
    cov[1:, 1:] = result.covariance
    corr = np.zeros((k, k))
    corr[0, 0] = 1.0
    corr[1:, 1:] = result.correlation
    return dc_replace(
        result, names=["p0_star", *result.names],
        values=np.concatenate([[stage1["value"]], result.values]),
        errors=np.concatenate([[stage1["error"]], result.errors]), covariance=cov,
        correlation=corr, chi2=result.chi2 + stage1["chi2"],
        dof=result.dof + stage1["n_points"] - 1,
        n_points=result.n_points + stage1["n_points"],
        fixed=[{"label": f["label"], "values": {n: v for n, v in f["values"].items()
                                                if n != "p0_star"}} for f in result.fixed])


# --- figures and table ------------------------------------------------------------------

def _continuum_curves(problem, result, data, settings):
    import rheoframe as rf

    values = dict(zip(result.names, result.values, strict=True))
    scale = values.get("orientation_scale", 1.0)
    model_values = {k: v for k, v in {**problem.fixed, **values}.items()
                    if k != "orientation_scale"}
    startup, flow = {}, {}
    rates = np.geomspace(min(settings.all_rates), max(settings.all_rates), 80)
    for p0 in sorted(data["startup"]):
        m = rf.models.TissueModel(p0=p0, **model_values)
        c = result_columns(rf.protocols.Startup(rate=settings.startup_rate,
                                                strain=settings.strain, n=301).run(m))
        startup[p0] = {"strain": c["strain"], "shear_stress": c["shear_stress"],
                       "orientation_xy": scale * c["orientation_xy"],
                       "perimeter": c["perimeter"]}
        f = result_columns(rf.protocols.FlowCurve(rates).run(m))
        flow[p0] = {"rate": rates, "shear_stress": f["shear_stress"],
                    "orientation_xy": scale * f["orientation_xy"], "perimeter": f["perimeter"]}
    return startup, flow


def plot_side_by_side(data: dict, startup: dict, flow: dict, settings: PaperSettings,
                      out: Path) -> list[Path]:
    """Fig. 2 and Fig. 3 as the paper lays them out: vertex (left), fitted continuum
    (right); rows shear stress, orientation ``sigma_xy``, perimeter; colour by ``p0``
    (:func:`rheoframe.apps.palette.p0_colour`, as in ``rheoframe figures``), continuum curves
    that coincide dashed in each colour in turn.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from rheoframe.apps.figures import DEFAULT_DPI, mark_coinciding

    rows = [("shear_stress", r"shear stress $\Sigma$ ($k_A A_0^2$)"),
            ("orientation_xy", r"orientation $\sigma_{xy}$ (dimensionless)"),
            ("perimeter", r"shape index $p$ (dimensionless)")]
    paths = []
    for name, vertex, continuum, x, title in [
            ("fig2_startup.png", data["startup"], startup, "strain",
             f"startup at rate {settings.startup_rate:g}"),
            ("fig3_flow_curves.png", data["flow"], flow, "rate", "steady state")]:
        fig, axes = plt.subplots(3, 2, figsize=(8.0, 8.4), sharex=True, sharey="row")
        for p0 in sorted(vertex):
            colour = p0_colour(p0)
            v = vertex[p0]
            for i, (col, _label) in enumerate(rows):
                mean, err = v[col]
                xs = v[x]
                if x == "rate":
                    axes[i, 0].errorbar(xs, mean, yerr=err, fmt="o-", ms=3, lw=1,
                                        color=colour, label=f"{p0:.2f}")
                else:
                    axes[i, 0].plot(xs, mean, color=colour, lw=1.1, label=f"{p0:.2f}")
                    axes[i, 0].fill_between(xs, mean - err, mean + err, color=colour,
                                            alpha=0.15, lw=0)
                axes[i, 1].plot(continuum[p0][x], continuum[p0][col], color=colour, lw=1.3)
        for i, (col, label) in enumerate(rows):
            axes[i, 0].set_ylabel(label)
            # the continuum orientation does not depend on p0: say where curves coincide
            p0s = sorted(continuum)
            note = mark_coinciding(axes[i, 1], continuum[p0s[0]][x],
                                   [continuum[p][col] for p in p0s],
                                   [p0_colour(p) for p in p0s], lw=1.3,
                                   logx=x == "rate")
            if note is not None:
                axes[i, 1].legend(handles=[note[0]], labels=[note[1]], loc="best",
                                  fontsize=6, frameon=False)
        for j in (0, 1):
            axes[-1, j].set_xlabel(r"strain $\gamma$ (dimensionless)" if x == "strain"
                                   else r"shear rate $\dot\gamma$ ($k_A / \zeta$)")
            if x == "rate":
                axes[-1, j].set_xscale("log")
        axes[0, 0].set_title(f"vertex model (N = {settings.cells}, {settings.seeds} seeds)",
                             fontsize=9)
        axes[0, 1].set_title("fitted constitutive model", fontsize=9)
        # one legend for the figure, below the panels: inside one it hides data
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, title="p0", loc="lower center", ncol=min(len(labels), 11),
                   fontsize=6, title_fontsize=7, frameon=False)
        fig.suptitle(f"{title}: vertex (left) and fitted continuum (right)", fontsize=10)
        fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
        path = out / name
        fig.savefig(path, dpi=DEFAULT_DPI)
        plt.close(fig)
        paths.append(path)
    return paths


def table(result, rigidity: dict, settings: PaperSettings) -> str:
    """Markdown table: fitted parameters against the paper's, and the rigidity transition."""
    values = dict(zip(result.names, zip(result.values, result.errors, strict=True),
                      strict=True))
    lines = ["| parameter | fitted | paper |", "|---|---|---|"]
    for name in ("p0_star", "alpha", "beta", "tau_p", "C", "orientation_scale", "tau0"):
        paper = PAPER_VALUES.get(name, {"C": "1 (units)", "tau0": "1 (units)",
                                        "orientation_scale": "-"}.get(name))
        if name in values:
            v, e = values[name]
            lines.append(f"| {name} | {v:.4g} +/- {e:.2g} | {paper} |")
        else:
            lines.append(f"| {name} | 1 (fixed) | {paper} |")
    if "tau0" in values:
        tp, t0 = values["tau_p"][0], values["tau0"][0]
        lines.append(f"| tau_p / tau0 | {tp / t0:.4g} | 0.1 |")
    lines += ["", "Vertex model's zero-shear rigidity transition, measured two ways:",
              "", "| estimate | p0* |", "|---|---|"]
    for k, v in rigidity.items():
        lines.append(f"| {k.replace('_', ' ')} | {v:.4g} |")
    how = ("varied with the sheared runs" if settings.joint_p0_star else
           "from the zero-shear rest states (stage 1), then fixed")
    lines += ["", f"p0_star: {how}.", "",
              f"Fit: reduced chi2 = {result.reduced_chi2:.3g} over {result.n_points} "
              f"points (dof {result.dof}); errors scaled by sqrt(reduced chi2) (the continuum "
              f"model is approximate). Settings: N_c = {settings.cells}, {settings.seeds} "
              f"seeds, strain {settings.strain:g}, p0 = {list(settings.p0s)}, rates = "
              f"{settings.all_rates}, orientation normalisation {settings.orientation!r}."]
    return "\n".join(lines) + "\n"


def run_paper(settings: PaperSettings | None, out: str | Path, *,
              workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, retry_failed: bool = False,
              from_data: str | Path | None = None) -> dict:
    """Run the whole loop (resumable: the store under ``out/store`` keeps finished runs).

    Parameters
    ----------
    settings : PaperSettings or None
        What to run; ``None`` with ``from_data`` (the settings are the data's).
    out : str or Path
        Output directory: the store, the fit's outputs and ``data/``, the seed-averaged
        curves (:mod:`.paper_data`) from which ``from_data`` refits.
    workers, scheduler, progress, retry_failed
        Of the sweep (:meth:`rheoframe.sweep.Sweep.run`).
    from_data : str or Path, optional
        Refit from a ``data/`` directory of an earlier run instead of running the sweep:
        no store is needed (the committed finite-size results are such directories).

    Returns
    -------
    dict
        A summary (also written to ``out/paper.json``): settings, rigidity transition,
        timings, the store's status (``None`` from data) and the runs' ``cost``.
    """
    from rheoframe.apps.paper_data import load_data, save_data
    from rheoframe.fit.output import write_outputs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    status: dict | None = None
    if from_data is not None:
        data, saved, cost = load_data(from_data)
        if settings is not None and settings != saved:
            raise ValueError(f"settings differ from those of the data in {from_data}: give "
                             f"none (they are the data's)")
        settings, t_sweep = saved, 0.0
    elif settings is None:
        raise ValueError("give settings, or from_data to refit an earlier run's data")
    else:
        data, status, t_sweep, cost = _run_sweep(settings, out, workers, scheduler, progress,
                                                 retry_failed)
    save_data(data, settings, out / "data", cost)
    rigidity = rigidity_transition(data)
    problem, result = fit_continuum(data, settings)
    write_outputs(problem, result, out / "fits")
    result.save(out / "parameters.json")
    (out / "report.txt").write_text(result.report())
    (out / "table.md").write_text(table(result, rigidity, settings))
    startup, flow = _continuum_curves(problem, result, data, settings)
    plot_side_by_side(data, startup, flow, settings, out)
    summary = {"settings": {k: (list(v) if isinstance(v, tuple) else v)
                            for k, v in asdict(settings).items()},
               "rigidity_transition": rigidity, "sweep_wall_s": t_sweep,
               "total_wall_s": time.perf_counter() - clock, "store": status, "cost": cost,
               "from_data": None if from_data is None else str(from_data)}
    (out / "paper.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary


def _run_sweep(settings: PaperSettings, out: Path, workers, scheduler, progress,
               retry_failed) -> tuple[dict, dict, float, dict]:
    """The vertex runs through the sweep store; their seed-averaged data, the store's
    status, the wall time and :func:`~.paper_data.sweep_cost`.
    """
    from rheoframe.apps.paper_data import sweep_cost
    from rheoframe.sweep import open as open_store

    clock = time.perf_counter()
    store_dir = out / "store"
    settings.sweep().run(store_dir, workers=workers, scheduler=scheduler, progress=progress,
                         retry_failed=retry_failed)
    t_sweep = time.perf_counter() - clock
    store = open_store(store_dir)
    status = store.status()
    data = collect(store, settings)
    missing = [p for p in settings.p0s if round(float(p), 6) not in data["startup"]]
    if missing:
        raise ValueError(f"no finished startup run at rate {settings.startup_rate:g} for "
                         f"p0 = {missing} ({status['failed']} of {status['total']} runs "
                         f"failed: see 'rheoframe sweep status {store_dir}'; rerun with "
                         f"--retry-failed to retry them)")
    if status["failed"]:
        print(f"rheoframe paper: {status['failed']} of {status['total']} vertex runs failed "
              f"and are left out (see 'rheoframe sweep status {store_dir}')")
    return data, status, t_sweep, sweep_cost(store)


# --- command line -------------------------------------------------------------------------

def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("give at least one number")
    return values


def _run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.scheduler is not None:
        raise SystemExit("rheoframe paper: give --workers or --scheduler, not both")
    changes = {k: getattr(args, k) for k in ("cells", "seeds", "strain", "n", "orientation",
                                             "startup_rate")
               if getattr(args, k) is not None}
    if args.p0 is not None:
        changes["p0s"] = args.p0
    if args.rates is not None:
        changes["rates"] = args.rates
    if args.vary_time_scale:
        changes["vary_time_scale"] = True
    if args.joint_p0_star:
        changes["joint_p0_star"] = True
    extra = {k: v for k, v in (("t1_rule", args.t1_rule), ("scheme", args.scheme))
             if v is not None}
    if extra:
        changes["extra"] = extra
    if args.from_data is not None:
        if changes or args.quick:
            raise SystemExit("rheoframe paper: --from-data refits with the data's own "
                             "settings; give no run settings with it")
        settings = None
    else:
        settings = PaperSettings.quick(**changes) if args.quick else PaperSettings(**changes)
    summary = run_paper(settings, args.out, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.no_progress, retry_failed=args.retry_failed,
                        from_data=args.from_data)
    print(Path(args.out, "table.md").read_text(), end="")
    print(f"vertex sweep {summary['sweep_wall_s']:.0f} s, total "
          f"{summary['total_wall_s']:.0f} s; wrote {Path(args.out) / 'parameters.json'}")
    return 0


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Register ``paper`` on the ``rheoframe`` command's subparsers."""
    p = subparsers.add_parser("paper", help="vertex sweeps + continuum fit: the paper's "
                              "Figs. 2 and 3 side by side", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="small run for 2 cores (<= 20 min): 64 cells, 2 seeds, strain 6, "
                        "p0 = 3.5..4.0 step 0.1, rates 1e-3, 1e-2, 1e-1")
    p.add_argument("--cells", type=int, help="cells per tiling (paper: 4096)")
    p.add_argument("--seeds", type=int, help="tilings per point (paper run: 3)")
    p.add_argument("--strain", type=float, help="strain of each run (paper: 10)")
    p.add_argument("--n", type=int, help="outputs per run")
    p.add_argument("--p0", type=_floats, help="comma-separated p0 values")
    p.add_argument("--rates", type=_floats, help="comma-separated flow-curve rates")
    p.add_argument("--startup-rate", type=float, help="rate of the startup curves (1e-3)")
    p.add_argument("--orientation", help="vertex orientation normalisation (default: paper)")
    p.add_argument("--vary-time-scale", action="store_true", help="fit tau0 too")
    p.add_argument("--joint-p0-star", action="store_true",
                   help="vary p0_star with the sheared runs (default: from the rest states)")
    p.add_argument("--t1-rule", choices=("energy", "always"),
                   help="vertex T1 rule (default: energy; the paper's: always)")
    p.add_argument("--scheme", choices=("rkc", "adaptive", "paper"),
                   help="vertex time stepper (default: rkc; the paper's: paper)")
    p.add_argument("--from-data", metavar="DIR",
                   help="refit from the data/ directory of an earlier run (no sweep)")
    p.add_argument("--workers", type=int, help="local Dask workers (default: cores)")
    p.add_argument("--scheduler", help="Dask scheduler address tcp://HOST:PORT")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--retry-failed", action="store_true",
                   help="rerun vertex runs recorded as failed (default: leave them out)")
    p.add_argument("--out", required=True, help="output directory (holds the store)")
    p.set_defaults(func=_run)
    return p
