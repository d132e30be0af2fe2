"""The main job: the continuum half of the paper's figures, as CSV plus PNG, PDF or SVG.

* Fig. 1 (``gd = 1e-6``, the quasistatic limit): stress vs strain for ``p0 = 3.80..4.10``;
  the linear modulus ``G0`` and the stiffening strain ``gamma_c`` (first strain where the
  stress exceeds ``1e-5``) vs ``p0``; the steady stress vs ``p0``.
* Fig. 2, right column (``gd = 1e-3``, ``p0 = 3.50..4.00``): stress, ``sigma_xy`` and ``p``
  vs strain.
* Fig. 3, right column: steady stress, ``sigma_xy`` and ``p`` vs rate.

Each panel is written on its own and, as in the paper, the three panels of each figure are
also stacked into one figure (``fig1_quasistatic``, ``fig2_startup``, ``fig3_flow_curves``).

Beyond the paper (:func:`protocol_data`): every other protocol on the tissue model, for a
solid (``p0 = 3.70``) and a liquid (``p0 = 4.00``).

Units are the paper's: stress in units of the modulus scale ``C`` and time in units of the
microscopic time ``tau0`` (both 1 in its fit); strains, ``p``, ``p0`` and ``sigma`` are
dimensionless.  Every curve of one ``p0`` has that ``p0``'s colour (:func:`p0_colour`, from
:mod:`rheoframe.apps.palette`: the paper's colour coding, and ``rheoframe paper``'s).  Where
curves coincide (the orientation of Figs. 2 and 3 does not depend on ``p0``) they are
dashed in each colour in turn and the legend says so (:func:`coinciding`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rheoframe.apps.palette import PAPER_COLOURS, p0_colour
from rheoframe.fit.output import DEFAULT_DPI
from rheoframe.flow import Flow
from rheoframe.models import TissueModel
from rheoframe.protocols import FlowCurve, Startup
from rheoframe.solvers import Rosenbrock

__all__ = ["Panel", "figure_data", "protocol_data", "layouts", "plot_panel", "plot_stack",
           "write_figures", "p0_colour", "coinciding", "mark_coinciding", "LAYOUTS", "COINCIDE_TOL",
           "add_subparser", "main", "GAMMA_C_LEVEL", "FORMATS", "DEFAULT_DPI", "PAPER_COLOURS"]

GAMMA_C_LEVEL = 1e-5
GAMMA_C_RTOL = 1e-9    # solver rtol for locating gamma_c (see figure_data)
FIG1_P0 = np.round(np.arange(3.80, 4.1001, 0.05), 2)
FIG1B_P0 = np.round(np.arange(3.60, 4.1201, 0.02), 2)
FIG2_P0 = np.round(np.arange(3.50, 4.0001, 0.05), 2)
RATES = np.logspace(-6, 1, 71)
PROTOCOL_P0 = (3.70, 4.00)

FORMATS = ("png", "pdf", "svg")
#: Print size of one panel, inches: 4.6 in at 300 dpi is 1380 px.
PANEL_SIZE = (4.6, 2.9)
#: Print size of a three-panel figure (one column of the paper), inches.
STACK_SIZE = (4.6, 6.6)
#: Line width of the curves, points.
LINE_WIDTH = 1.1
#: Curves closer than this fraction of a panel's data range (of its logarithm on a log
#: axis) are drawn as coinciding (:func:`coinciding`): well under the 1.1 pt line width
#: on a panel of ~120 pt.
COINCIDE_TOL = 0.004
#: Shortest stretch of coinciding curves that is marked, as a fraction of the x range.
COINCIDE_MIN_EXTENT = 0.01
#: Two curves close over less than this fraction of the x range that leave in the other
#: order cross there; they are not marked as coinciding.
COINCIDE_CROSSING = 0.1
#: Dash length where curves coincide, points: each curve's colour in turn.
COINCIDE_DASH = 2.5

# axis labels (mathtext), each with its units
STRAIN = r"strain $\gamma = \dot\gamma t$ (dimensionless)"
STRESS = r"shear stress $\Sigma$ (units of $C$)"
ORIENTATION = r"orientation $\sigma_{xy}$ (dimensionless)"
PERIMETER = r"cell perimeter $p$ (dimensionless)"
RATE = r"shear rate $\dot\gamma$ (units of $1/\tau_0$)"
P0 = r"target shape index $p_0$ (dimensionless)"
TIME = r"time $t$ (units of $\tau_0$)"


@dataclass
class Panel:
    """One panel: named columns (the first is the x axis) and how to draw them.

    Parameters
    ----------
    name : str
        File stem of the panel (``<name>.csv``, ``<name>.png``).
    title : str
        Short mathtext title.
    columns : dict of str to ndarray
        Column name -> values, each of shape ``(n,)``; the first is the x axis.  The names
        are the CSV header.
    xlabel, ylabel : str
        Axis labels (mathtext), with units or "dimensionless".
    logx, logy : bool
        Logarithmic axes.
    style : dict of str to str, optional
        Column -> matplotlib line style (default solid).
    p0 : dict of str to float, optional
        Column -> target shape index whose colour (:func:`p0_colour`) the curve takes.
    labels : dict of str to str, optional
        Column -> legend entry (default the column name).
    legend_title : str
        Title of the legend (mathtext), naming what the entries list.
    """

    name: str
    title: str
    columns: dict
    xlabel: str
    ylabel: str
    logx: bool = False
    logy: bool = False
    style: dict | None = None
    p0: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    legend_title: str = ""


def _curves(x_name: str, x, p0s, ys) -> dict:
    """Panel keyword arguments for one curve per ``p0``: columns, colours and labels."""
    cols = {x_name: x}
    names = [f"p0={p0:.2f}" for p0 in p0s]
    cols.update(zip(names, ys, strict=True))
    return {"columns": cols, "p0": dict(zip(names, p0s, strict=True)),
            "labels": {n: f"{p0:.2f}" for n, p0 in zip(names, p0s, strict=True)},
            "legend_title": "$p_0$"}


def _quiet(message: str) -> None:
    """The default ``progress``: say nothing."""


def figure_data(n: int = 2001, solver=None, strain: float = 10.0, *,
                progress: Callable[[str], None] = _quiet) -> list[Panel]:
    """Compute every panel of the paper's continuum figures (no plotting).

    Parameters
    ----------
    n : int
        Outputs per startup curve.
    solver : Solver, optional
        Integrator (default: :class:`~rheoframe.solvers.Rosenbrock` at its default
        ``rtol = 1e-7``, and at ``GAMMA_C_RTOL`` for the threshold strain ``gamma_c``).
    strain : float
        Final strain of the startup curves, dimensionless.
    progress : callable, optional
        ``progress(message)`` is called as each group of runs starts (default: nothing).

    Returns
    -------
    list of Panel
        Fig. 1a-c, then Fig. 2 (right column) and Fig. 3 (right column), top to bottom.
    """
    opts = {} if solver is None else {"solver": solver}
    # gamma_c is located on the dense output of the step that crosses the threshold; on the
    # solid side that step starts at rest and ends ~20x above the threshold, so its
    # interpolation error (relative to the step's end) is ~20 rtol at the crossing: the
    # event gets the tolerance that makes gamma_c as accurate as the curves (1e-6).
    event_opts = {"solver": Rosenbrock(rtol=GAMMA_C_RTOL)} if solver is None else opts
    panels = []
    # Fig. 1: slow shear
    progress(f"Fig. 1a: shear startup at rate 1e-6, {len(FIG1_P0)} values of p0")
    runs = [Startup(1e-6, strain, n).run(TissueModel(p0=p0), **opts) for p0 in FIG1_P0]
    panels.append(Panel("fig1a_stress_strain", r"Fig. 1a: $\dot\gamma = 10^{-6}$",
                        xlabel=STRAIN, ylabel=STRESS,
                        **_curves("strain", runs[0].strain, FIG1_P0,
                                  [r.shear_stress for r in runs])))
    progress(f"Fig. 1b, c: modulus, threshold strain and steady stress, {len(FIG1B_P0)} "
             "values of p0")
    g0, gc = [], []
    for p0 in FIG1B_P0:
        m = TissueModel(p0=p0)
        g0.append(m.tangent_modulus(Flow.simple_shear(1e-6))[0, 1])
        r = Startup(1e-6, strain, 2, threshold=GAMMA_C_LEVEL, stop_at_threshold=True).run(
            m, **event_opts)
        gc.append(r.info["events"]["shear_stress"]["strain"])
    panels.append(Panel("fig1b_modulus_critical_strain",
                        r"Fig. 1b: $G_0$ (dashed), $\gamma_c$ (solid)",
                        {"p0": FIG1B_P0, "G0": np.array(g0), "gamma_c": np.array(gc)},
                        P0, "$G_0$ (units of $C$)\n" r"$\gamma_c$ (dimensionless)",
                        style={"G0": "--"},
                        labels={"G0": r"$G_0 = d\Sigma/d\gamma|_{\gamma=0}$",
                                "gamma_c": r"$\gamma_c$: $\Sigma > 10^{-5}$"}))
    steady = [FlowCurve([1e-6]).run(TissueModel(p0=p0)).shear_stress[0] for p0 in FIG1B_P0]
    panels.append(Panel("fig1c_steady_stress", r"Fig. 1c: steady stress, $\dot\gamma = 10^{-6}$",
                        {"p0": FIG1B_P0, "steady_stress": np.array(steady)}, P0,
                        r"steady shear stress $\Sigma$ (units of $C$)",
                        labels={"steady_stress": r"$\Sigma(\gamma \to \infty)$"}))
    # Fig. 2, right: startup at gd = 1e-3
    progress(f"Fig. 2: shear startup at rate 1e-3, {len(FIG2_P0)} values of p0")
    runs = [Startup(1e-3, strain, n).run(TissueModel(p0=p0), **opts) for p0 in FIG2_P0]
    for key, label, get in (("stress", STRESS, lambda r: r.shear_stress),
                            ("orientation", ORIENTATION, lambda r: r["orientation"][:, 0, 1]),
                            ("perimeter", PERIMETER, lambda r: r["perimeter"])):
        panels.append(Panel(f"fig2_{key}", r"Fig. 2 (right): $\dot\gamma = 10^{-3}$",
                            xlabel=STRAIN, ylabel=label,
                            **_curves("strain", runs[0].strain, FIG2_P0,
                                      [get(r) for r in runs])))
    # Fig. 3, right: flow curves
    progress(f"Fig. 3: flow curves, {len(RATES)} rates, {len(FIG2_P0)} values of p0")
    curves = [FlowCurve(RATES).run(TissueModel(p0=p0)) for p0 in FIG2_P0]
    for key, label, get in (("stress", STRESS, lambda f: f.shear_stress),
                            ("orientation", ORIENTATION, lambda f: f["orientation"][:, 0, 1]),
                            ("perimeter", PERIMETER, lambda f: f["perimeter"])):
        panels.append(Panel(f"fig3_{key}", "Fig. 3 (right): steady state",
                            xlabel=RATE, ylabel="steady " + label, logx=True, logy=True,
                            **_curves("rate", RATES, FIG2_P0, [get(f) for f in curves])))
    return panels


def protocol_data(*, progress: Callable[[str], None] = _quiet) -> list[Panel]:
    """Compute the panels of the protocols the paper does not study, on the tissue model.

    Parameters
    ----------
    progress : callable, optional
        ``progress(message)`` is called as each protocol starts (default: nothing).

    Returns
    -------
    list of Panel
        Creep, planar extension, step strain, cessation and oscillatory shear, each for a
        solid (``p0 = 3.70``) and a liquid (``p0 = 4.00``).
    """
    from rheoframe.protocols import (
        AmplitudeSweep,
        Cessation,
        Creep,
        ExtensionalFlowCurve,
        Oscillatory,
        PlanarExtension,
        StepStrain,
    )
    from rheoframe.protocols.extension import extensional_viscosity

    panels = []
    # creep below and above the yield stress: colour = p0, line style = S0
    progress("creep at 0.5, 1.1 and 2 times the yield stress")
    dashes = {0.5: ":", 1.1: "--", 2.0: "-"}
    cols: dict[str, Any] = {}
    p0s: dict[str, float] = {}
    styles: dict[str, str] = {}
    labels: dict[str, str] = {}
    for p0 in PROTOCOL_P0:
        model = TissueModel(p0=p0)
        for fraction, dash in dashes.items():
            creep = Creep(fraction * model.yield_stress, 1e3, n=101, decades=7)
            cols.setdefault("time", creep.times()[1:])
            name = f"p0={p0:.2f} S0={fraction:g} Sigma_Y"
            cols[name] = creep.rate(creep.run(model))[1:]
            p0s[name], styles[name] = p0, dash
            labels[name] = f"{p0:.2f}, {fraction:g}"
    panels.append(Panel("creep_rate", r"Creep at $\Sigma_0 = (0.5, 1.1, 2)\,\Sigma_Y$", cols,
                        TIME, r"shear rate $\dot\gamma$ (units of $1/\tau_0$)", logx=True,
                        logy=True, style=styles, p0=p0s, labels=labels,
                        legend_title=r"$p_0$, $\Sigma_0/\Sigma_Y$"))
    # planar extension: steady eta_P, Trouton ratio (critical rate e_c = (beta - 1)/tau0 = 1)
    progress("planar extension: steady states and startup")
    rates = np.geomspace(1e-6, 0.99, 71)
    ext = [ExtensionalFlowCurve(rates).run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]
    shear = [FlowCurve(2 * rates).run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]  # same |D|
    eta = [extensional_viscosity(f) for f in ext]
    trouton = [h * 2 * rates / s.shear_stress for h, s in zip(eta, shear, strict=True)]
    erate = r"extension rate $\dot\epsilon$ (units of $1/\tau_0$)"
    for key, title, label, ys in (
            ("viscosity", "Planar extension: steady viscosity",
             r"$\eta_P = (\Sigma_{xx} - \Sigma_{yy})/\dot\epsilon$ (units of $C\tau_0$)", eta),
            ("trouton", "Planar extension: Trouton ratio",
             r"$\eta_P(\dot\epsilon)\,/\,\eta_S(2\dot\epsilon)$ (dimensionless)", trouton)):
        panels.append(Panel(f"extension_{key}", title, xlabel=erate, ylabel=label, logx=True,
                            logy=True, **_curves("rate", rates, PROTOCOL_P0, ys)))
    runs = [PlanarExtension(1e-3, 5.0, 1001).run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]
    panels.append(Panel("extension_startup",
                        r"Planar extension startup, $\dot\epsilon = 10^{-3}$",
                        xlabel=r"Hencky strain $\epsilon = \dot\epsilon t$ (dimensionless)",
                        ylabel=r"$N = \Sigma_{xx} - \Sigma_{yy}$ (units of $C$)",
                        **_curves("strain", runs[0].strain, PROTOCOL_P0,
                                  [r.normal_stress_difference for r in runs])))
    # step strain: G(t, g0) for small and large steps; colour = p0, line style = g0
    progress("step strain")
    amplitudes = {0.01: ":", 0.1: "--", 1.0: "-"}
    steps = {(p0, g0): StepStrain(g0, 20.0, n=121) for p0 in PROTOCOL_P0 for g0 in amplitudes}
    G = {f"p0={p0:.2f} g0={g0:g}": s.relaxation_modulus(s.run(TissueModel(p0=p0)))[1:]
         for (p0, g0), s in steps.items()}
    t = steps[PROTOCOL_P0[0], 0.01].times()[1:]                        # shared grid, t > 0
    keys = [(p0, g0) for p0 in PROTOCOL_P0 for g0 in amplitudes]
    names = list(G)
    panels.append(Panel("step_strain_modulus", r"Step strain: relaxation modulus",
                        {"time": t, **G}, r"time since the step $t$ (units of $\tau_0$)",
                        r"$G(t, \gamma_0) = \Sigma(t)/\gamma_0$ (units of $C$)", logx=True,
                        style={n: amplitudes[g0] for n, (_, g0) in zip(names, keys,
                                                                        strict=True)},
                        p0={n: p0 for n, (p0, _) in zip(names, keys, strict=True)},
                        labels={n: f"{p0:.2f}, {g0:g}"
                                for n, (p0, g0) in zip(names, keys, strict=True)},
                        legend_title=r"$p_0$, $\gamma_0$"))
    # cessation after steady shear
    progress("cessation of steady shear")
    stop = Cessation(0.1, None, 500.0, n=121)
    runs = [stop.run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]
    since = r"time since the stop $t - t_s$ (units of $\tau_0$)"
    for key, label, get in (("stress", STRESS, lambda r: r.shear_stress[1:]),
                            ("p", PERIMETER, lambda r: r["perimeter"][1:])):
        panels.append(Panel(f"cessation_{key}",
                            r"Cessation of steady shear at $\dot\gamma = 0.1$",
                            xlabel=since, ylabel=label, logx=True,
                            **_curves("time", stop.times()[1:], PROTOCOL_P0,
                                      [get(r) for r in runs])))
    progress("oscillatory shear: a large-amplitude cycle and an amplitude sweep")
    models = [TissueModel(p0=p0) for p0 in PROTOCOL_P0]
    loops = [Oscillatory(1.0, 1.0).run(m).response for m in models]
    panels.append(Panel("oscillatory_lissajous",
                        r"LAOS, $\gamma_0 = 1$, $\omega = 1/\tau_0$ (last period)",
                        xlabel=r"strain $\gamma$ (dimensionless)", ylabel=STRESS,
                        **_curves("strain", loops[0].strain, PROTOCOL_P0,
                                  [r.shear_stress for r in loops])))
    amplitudes = np.logspace(-2, 0.5, 12)  # type: ignore[assignment]
    sweeps = [AmplitudeSweep(amplitudes, frequency=1.0).run(m) for m in models]
    cols, p0s, styles, labels = {"amplitude": amplitudes}, {}, {}, {}
    for m, sw in zip(models, sweeps, strict=True):
        for prime, symbol, values, dash in (("'", "G\u2032", sw.storage_modulus, "-"),
                                            ("''", "G\u2033", sw.loss_modulus, "--")):
            name = f"G{prime}_p0={m.p0:.2f}"
            cols[name], p0s[name], styles[name] = values, m.p0, dash
            labels[name] = f"{m.p0:.2f}, {symbol}"
    panels.append(Panel("oscillatory_amplitude_sweep",
                        r"LAOS amplitude sweep, $\omega = 1/\tau_0$", cols,
                        r"strain amplitude $\gamma_0$ (dimensionless)",
                        r"$G'$ (solid), $G''$ (dashed) (units of $C$)", logx=True, logy=True,
                        style=styles, p0=p0s, labels=labels, legend_title="$p_0$, modulus"))
    return panels


#: The paper's three-panel figures: stem -> (panel names top to bottom, x shared, title).
LAYOUTS = {
    "fig1_quasistatic": (("fig1a_stress_strain", "fig1b_modulus_critical_strain",
                          "fig1c_steady_stress"), False,
                         r"Fig. 1: quasistatic shear, $\dot\gamma = 10^{-6}$"),
    "fig2_startup": (("fig2_stress", "fig2_orientation", "fig2_perimeter"), True,
                     r"Fig. 2 (right column): shear startup, $\dot\gamma = 10^{-3}$"),
    "fig3_flow_curves": (("fig3_stress", "fig3_orientation", "fig3_perimeter"), True,
                         "Fig. 3 (right column): steady state"),
}


def layouts(panels: list[Panel]) -> dict[str, list[Panel]]:
    """Group the single panels into the paper's three-panel figures.

    Parameters
    ----------
    panels : list of Panel
        The panels of :func:`figure_data`.

    Returns
    -------
    dict of str to list of Panel
        Figure stem -> its three panels, top to bottom.
    """
    by_name = {p.name: p for p in panels}
    return {stem: [by_name[n] for n in names] for stem, (names, *_) in LAYOUTS.items()
            if all(n in by_name for n in names)}


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076"
                              "\u2077\u2078\u2079")


def _decade(value: float, _pos=None) -> str:
    """Format a log-axis tick label in Unicode superscripts (``10⁻⁶``).

    Mathtext tick labels would be parsed afresh for every panel and dominate the plotting
    time.
    """
    exponent = np.log10(value) if value > 0 else np.nan
    if np.isfinite(exponent) and abs(exponent - round(exponent)) < 1e-9:
        return "10" + str(int(round(exponent))).translate(_SUPERSCRIPT)
    return f"{value:g}"


def _log_axis(axis, values: list) -> None:
    """Log scale with decade labels; below two decades of data, 1-2-5 ticks in plain numbers."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    positive = np.concatenate([np.ravel(v) for v in values])
    positive = positive[np.isfinite(positive) & (positive > 0)]
    narrow = positive.size and np.log10(positive.max() / positive.min()) < 2
    axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0) if narrow else (1.0,)))
    axis.set_minor_locator(NullLocator())             # minor log ticks cost ~0.1 s a panel
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}") if narrow
                             else FuncFormatter(_decade))


def coinciding(ys, log: bool = False, tol: float = COINCIDE_TOL) -> list[tuple]:
    """Where curves coincide on a figure: groups of curves and the samples they share.

    At each sample the curves are sorted and grouped from the lowest up: a curve joins the
    group of the lowest curve not more than ``tol`` times the data range below it (no
    chaining: a group spans at most ``tol``).  Each group of two or more curves is reported
    once per unbroken stretch of samples where it is a group.

    Parameters
    ----------
    ys : sequence of ndarray
        The curves, each of shape ``(n,)``, on one x grid.
    log : bool
        Compare ``log10`` of the values (a logarithmic axis); values <= 0 never coincide.
    tol : float
        Largest distance of coinciding curves, as a fraction of the range of all the values.

    Returns
    -------
    list of tuple
        ``(members, start, stop)``: indices into ``ys`` (two or more, ascending) that
        coincide at samples ``start, ..., stop - 1``; sorted by ``start``.
    """
    y = np.array([np.asarray(v, dtype=float) for v in ys])
    if y.ndim != 2 or y.shape[0] < 2:
        return []
    if log:
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.where(y > 0, np.log10(np.where(y > 0, y, 1.0)), np.nan)
    values = y[np.isfinite(y)]
    if values.size == 0:
        return []
    width = tol * max(float(np.ptp(values)), 1e-300)
    order = np.argsort(np.where(np.isfinite(y), y, np.inf), axis=0, kind="stable")
    ranked = np.take_along_axis(y, order, axis=0)
    labels = np.zeros(y.shape, dtype=int)        # group number, in sorted order
    leader = ranked[0].copy()
    for k in range(1, y.shape[0]):
        new = ~(ranked[k] - leader <= width)     # NaN: a group of its own
        labels[k] = labels[k - 1] + new
        leader = np.where(new, ranked[k], leader)
    group = np.empty(y.shape, dtype=int)       # group number of each curve
    np.put_along_axis(group, order, labels, axis=0)
    finite = np.isfinite(y)
    same = (group[:, None, :] == group[None, :, :]) & finite[:, None, :] & finite[None, :, :]
    index = np.arange(y.shape[0])
    bits = (same * (1 << index)[None, :, None]).sum(axis=1)  # curve -> its group, as bits
    groups = {}
    for value in np.unique(bits):
        members = tuple(int(i) for i in np.flatnonzero((int(value) >> index) & 1))
        if len(members) > 1:
            groups[members] = np.any(bits == value, axis=0)
    runs = []
    for members, mask in groups.items():
        edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
        runs += [(members, int(a), int(b)) for a, b in zip(edges[::2], edges[1::2],
                                                           strict=True)]
    return sorted(runs, key=lambda run: (run[1], run[0]))


def _dashes_in_turn(rank: int, count: int, dash: float, lw: float) -> tuple:
    """Line style of member ``rank`` of ``count`` coinciding curves: dashes of ``dash``
    points, one curve after the other, so that each colour shows once per period.
    """
    on = dash / lw                                 # matplotlib scales dashes by the width
    return ((count - rank) % count * on, (on, (count - 1) * on))


def mark_coinciding(ax, x, ys, colours, log: bool = False, lw: float = LINE_WIDTH,
                    logx: bool = False):
    """Overlay the stretches where curves coincide with dashes of each curve's colour in
    turn, so that every colour shows there.

    Stretches shorter than ``COINCIDE_MIN_EXTENT`` of the x range are left out, and so are
    crossings (two curves that leave a stretch shorter than ``COINCIDE_CROSSING`` of the x
    range in the other order than they entered it): curves that only cross or touch do
    not coincide.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes the curves are drawn on.
    x : ndarray
        Shared x values, shape ``(n,)``.
    ys : sequence of ndarray
        The curves, each of shape ``(n,)``.
    colours : sequence of str
        Colour of each curve.
    log : bool
        The y axis is logarithmic (see :func:`coinciding`).
    lw : float
        Line width of the curves, points.
    logx : bool
        The x axis is logarithmic (stretch lengths are compared in ``log10 x``).

    Returns
    -------
    tuple or None
        The legend entry that says so, ``(handles, label)`` (a tuple of lines, drawn on top
        of one another in a legend, and ``"all N coincide"`` or ``"coinciding"``), or None
        where no curves coincide.
    """
    from matplotlib.lines import Line2D

    with np.errstate(divide="ignore", invalid="ignore"):
        xs = np.log10(np.asarray(x, dtype=float)) if logx else np.asarray(x, dtype=float)
    finite = xs[np.isfinite(xs)]
    span = float(np.ptp(finite)) if finite.size else 0.0

    def crossing(members: tuple, start: int, stop: int) -> bool:
        if len(members) != 2 or start == 0 or stop == len(xs):
            return False
        i, j = members
        return bool((ys[i][start - 1] - ys[j][start - 1]) * (ys[i][stop] - ys[j][stop]) < 0)

    runs = [(m, a, b) for m, a, b in coinciding(ys, log=log)
            if np.ptp(xs[a:b]) >= COINCIDE_MIN_EXTENT * span > 0
            and not (np.ptp(xs[a:b]) < COINCIDE_CROSSING * span and crossing(m, a, b))]
    for members, start, stop in runs:
        part = slice(start, min(stop + 1, len(x)))     # on to the next sample: no gaps
        if part.stop - part.start < 2:
            continue
        for rank, i in enumerate(members):
            ax.plot(x[part], ys[i][part], color=colours[i], lw=lw, zorder=2.1,
                    linestyle=_dashes_in_turn(rank, len(members), COINCIDE_DASH, lw),
                    dash_capstyle="butt", label="_coinciding")
    if not runs:
        return None
    everywhere = any(len(m) == len(ys) and a == 0 and b == len(x) for m, a, b in runs)
    widest = max(runs, key=lambda run: len(run[0]))[0]
    proxies = tuple(Line2D([], [], color=colours[i], lw=lw,
                           linestyle=_dashes_in_turn(r, len(widest), 1.2, lw))
                    for r, i in enumerate(widest))
    label = f"all {len(ys)} coincide" if everywhere else "coinciding"
    return proxies, label


def _draw(ax, panel: Panel) -> tuple[list, list]:
    """Draw one panel's curves on ``ax``.

    Returns the legend entries, ``(handles, labels)``: one line per curve, and, where
    curves coincide (:func:`coinciding`; curves of a ``p0`` colour in a panel whose line
    styles say nothing else), one more that says so.
    """
    x_name, *names = panel.columns
    x = panel.columns[x_name]
    handles, labels = [], []
    lw = LINE_WIDTH
    plain = []                                     # curves that may be drawn coinciding
    for i, name in enumerate(names):
        p0 = panel.p0.get(name)
        colour = p0_colour(p0) if p0 is not None else ("C0", "C3", "C2")[i % 3]
        style = (panel.style or {}).get(name, "-")
        (line,) = ax.plot(x, panel.columns[name], style, color=colour, lw=lw,
                          label=panel.labels.get(name, name))
        handles.append(line)
        labels.append(line.get_label())
        if p0 is not None and not panel.style:
            plain.append((panel.columns[name], colour))
    if len(plain) > 1:
        note = mark_coinciding(ax, x, [y for y, _ in plain], [c for _, c in plain],
                               panel.logy, lw, logx=panel.logx)
        if note is not None:
            handles.append(note[0])
            labels.append(note[1])
    if panel.logx:
        ax.set_xscale("log")
        _log_axis(ax.xaxis, [x])
    if panel.logy:
        ax.set_yscale("log")
        _log_axis(ax.yaxis, [panel.columns[name] for name in names])
    ax.set_ylabel(panel.ylabel)
    return handles, labels


def _legend(ax, handles: list, labels: list, title: str) -> None:
    """One legend to the right of ``ax``, outside the axes (never over the data).

    Entries are plain text under a mathtext title (``$p_0$``): mathtext entries would each
    be parsed afresh for every panel.  A tuple handle (the coinciding curves) draws its
    lines on top of one another.
    """
    if len(handles) > 1 or (handles and isinstance(handles[0], tuple)):
        ax.legend(handles=handles, labels=labels, loc="upper left",
                  bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False,
                  fontsize=6.5, title_fontsize=7, handlelength=2.2, title=title or None,
                  alignment="left")


def _rc() -> dict:
    """Matplotlib settings of the publication figures (print sizes, embedded fonts)."""
    return {"font.size": 8, "axes.labelsize": 8, "axes.titlesize": 8, "xtick.labelsize": 7,
            "ytick.labelsize": 7, "axes.linewidth": 0.6, "xtick.major.width": 0.6,
            "ytick.major.width": 0.6, "svg.fonttype": "none", "pdf.fonttype": 42,
            "path.simplify": True}


def plot_panel(panel: Panel):
    """Draw one panel as a figure at print size (4.6 x 2.9 in), legend right of the axes.

    Parameters
    ----------
    panel : Panel
        What to draw.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not registered with pyplot; save it with ``fig.savefig``).
    """
    import matplotlib as mpl
    from matplotlib.figure import Figure

    with mpl.rc_context(_rc()):
        fig = Figure(figsize=PANEL_SIZE)
        ax = fig.subplots()
        fig.subplots_adjust(left=0.13, right=0.68, bottom=0.15, top=0.91)
        handles, labels = _draw(ax, panel)
        ax.set_xlabel(panel.xlabel)
        ax.set_title(panel.title)
        _legend(ax, handles, labels, panel.legend_title)
    return fig


def plot_stack(stem: str, panels: list[Panel]):
    """Draw three panels stacked top to bottom and lettered (a)-(c), as in the paper.

    Parameters
    ----------
    stem : str
        One of ``LAYOUTS`` (``"fig1_quasistatic"``, ``"fig2_startup"``,
        ``"fig3_flow_curves"``).
    panels : list of Panel
        Its three panels, top to bottom (see :func:`layouts`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure at print size (4.6 x 6.6 in).
    """
    import matplotlib as mpl
    from matplotlib.figure import Figure

    if stem not in LAYOUTS:
        raise ValueError(f"stem = {stem!r} is not a layout: use one of {', '.join(LAYOUTS)}")
    _, sharex, title = LAYOUTS[stem]
    with mpl.rc_context(_rc()):
        fig = Figure(figsize=STACK_SIZE)
        axes = fig.subplots(3, 1, sharex=sharex)
        fig.subplots_adjust(left=0.15, right=0.70, bottom=0.07, top=0.94,
                            hspace=0.14 if sharex else 0.42)
        for letter, ax, panel in zip("abc", axes, panels, strict=True):
            handles, labels = _draw(ax, panel)
            if "\n" not in panel.ylabel:                       # two lines when stacked
                ax.set_ylabel(panel.ylabel.replace(" (", "\n(", 1))
            ax.set_title(f"({letter})", loc="left", fontweight="bold")
            if not sharex or ax is axes[-1]:
                ax.set_xlabel(panel.xlabel)
            if not sharex or ax is axes[0]:          # shared curves: one legend, at the top
                _legend(ax, handles, labels, panel.legend_title)
            elif isinstance(handles[-1], tuple):      # below it, only where curves coincide
                _legend(ax, handles[-1:], labels[-1:], "")
        fig.align_ylabels(axes)
        fig.suptitle(title, x=0.13, y=0.985, ha="left", fontsize=8)
    return fig


def _save(fig, path: Path, fmt: str, dpi: int) -> None:
    import matplotlib as mpl

    opts = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}    # fast encode
    with mpl.rc_context(_rc()):
        fig.savefig(path, format=fmt, dpi=dpi, **opts)


def _check_output(fmt: str, dpi: int) -> None:
    if fmt not in FORMATS:
        raise ValueError(f"fmt = {fmt!r} is not supported: use one of {', '.join(FORMATS)}")
    if isinstance(dpi, bool) or not isinstance(dpi, int | np.integer):
        raise TypeError(f"dpi must be an int, got {type(dpi).__name__}")
    if not 50 <= dpi <= 2400:
        raise ValueError(f"dpi = {dpi} is out of range: use 50 <= dpi <= 2400")


def write_figures(out: str | Path, n: int = 2001, fmt: str = "png",
                  dpi: int = DEFAULT_DPI, *,
                  progress: Callable[[str], None] = _quiet) -> list[Path]:
    """Compute every panel, then write its data and its figure under ``out``.

    Parameters
    ----------
    out : str or Path
        Output directory (created if missing).
    n : int
        Outputs per startup curve.
    fmt : {"png", "pdf", "svg"}
        Figure format.
    dpi : int
        Resolution of raster output, dots per inch at print size (panels are 4.6 in wide,
        so the default 300 gives 1380 px); 50 to 2400.
    progress : callable, optional
        ``progress(message)`` is called as each group of runs, and the plotting, starts
        (default: nothing).

    Returns
    -------
    list of Path
        ``<panel>.csv`` and ``<panel>.<fmt>`` for each panel, then ``<figure>.<fmt>`` for
        each three-panel figure.
    """
    _check_output(fmt, dpi)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    paper = figure_data(n=n, progress=progress)
    panels = paper + protocol_data(progress=progress)
    stacks = layouts(paper)
    progress(f"plotting {len(panels)} panels and {len(stacks)} three-panel figures "
             f"({fmt.upper()}, {dpi} dpi)")
    for panel in panels:
        cols = panel.columns
        csv = out / f"{panel.name}.csv"
        np.savetxt(csv, np.column_stack(list(cols.values())), delimiter=",",
                   header=",".join(cols), comments="")
        image = out / f"{panel.name}.{fmt}"
        _save(plot_panel(panel), image, fmt, dpi)
        written += [csv, image]
    for stem, stack in stacks.items():
        image = out / f"{stem}.{fmt}"
        _save(plot_stack(stem, stack), image, fmt, dpi)
        written.append(image)
    return written


def _cold_start_note() -> str | None:
    """What a first run does, where the code cache holds no tissue-model code yet."""
    from rheoframe import cache

    directory = cache.cache_dir()
    if any(e.stem.startswith("rf_tissuemodel") for e in cache.entries(directory)):
        return None
    return (f"no compiled tissue-model code in {directory} yet: this first run derives the "
            "model's equations with sympy and compiles them with numba as each new flow "
            "comes up (about two minutes of CPU time); later runs reuse them")


def main(out: str | Path, n: int = 2001, fmt: str = "png", dpi: int = DEFAULT_DPI) -> None:
    """Console entry: write the figures, saying on stderr what it is doing, and where and
    how long on stdout.

    Parameters
    ----------
    out : str or Path
        Output directory.
    n : int
        Outputs per startup curve.
    fmt : {"png", "pdf", "svg"}
        Figure format.
    dpi : int
        Resolution of raster output, dots per inch.
    """
    start = time.perf_counter()

    def say(message: str) -> None:
        print(f"rheoframe figures [{time.perf_counter() - start:5.1f} s]: {message}",
              file=sys.stderr, flush=True)

    _check_output(fmt, dpi)
    note = _cold_start_note()
    if note is not None:
        say(note)
    written = write_figures(out, n=n, fmt=fmt, dpi=dpi, progress=say)
    csvs = sum(p.suffix == ".csv" for p in written)
    print(f"wrote {len(written)} files ({csvs} panels as CSV + {fmt.upper()}, "
          f"{len(written) - 2 * csvs} three-panel figures) to {Path(out).resolve()} "
          f"in {time.perf_counter() - start:.2f} s")


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f"must be an integer >= 2, got {text}")
    return value


def _dpi(text: str) -> int:
    value = int(text)
    if not 50 <= value <= 2400:
        raise argparse.ArgumentTypeError(f"must be an integer in 50..2400, got {text}")
    return value


def _run(args: argparse.Namespace) -> None:
    main(args.out, n=args.n, fmt=args.format, dpi=args.dpi)


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Add the ``figures`` subcommand to the ``rheoframe`` command line.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The ``figures`` parser; its ``func`` default runs it.
    """
    fig = subparsers.add_parser(
        "figures", help="reproduce the paper's continuum figures (CSV + PNG/PDF/SVG)",
        description="Reproduce the continuum figures of the paper, one CSV and one image "
                    "per panel, plus the paper's three-panel figures.")
    fig.add_argument("--out", default="figures", help="output directory (default: figures)")
    fig.add_argument("--n", type=_positive_int, default=2001,
                     help="outputs per startup curve (default: 2001)")
    fig.add_argument("--format", choices=FORMATS, default="png",
                     help="figure format (default: png)")
    fig.add_argument("--dpi", type=_dpi, default=DEFAULT_DPI,
                     help=f"raster resolution at print size, 50-2400 (default: {DEFAULT_DPI}; "
                          "panels are 4.6 in wide)")
    fig.set_defaults(func=_run)
    return fig
