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
dimensionless.  Every curve of one ``p0`` has that ``p0``'s colour (:func:`p0_colour`), the
paper's colour coding.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .flow import Flow
from .models import TissueModel
from .protocols import FlowCurve, Startup
from .solvers import Rosenbrock

__all__ = ["Panel", "figure_data", "protocol_data", "layouts", "plot_panel", "plot_stack",
           "write_figures", "p0_colour", "LAYOUTS",
           "add_subparser", "main", "GAMMA_C_LEVEL", "FORMATS", "DEFAULT_DPI", "PAPER_COLOURS"]

GAMMA_C_LEVEL = 1e-5
GAMMA_C_RTOL = 1e-9    # solver rtol for locating gamma_c (see figure_data)
FIG1_P0 = np.round(np.arange(3.80, 4.1001, 0.05), 2)
FIG1B_P0 = np.round(np.arange(3.60, 4.1201, 0.02), 2)
FIG2_P0 = np.round(np.arange(3.50, 4.0001, 0.05), 2)
RATES = np.logspace(-6, 1, 71)
PROTOCOL_P0 = (3.70, 4.00)

FORMATS = ("png", "pdf", "svg")
DEFAULT_DPI = 300
#: Print size of one panel, inches: 4.6 in at 300 dpi is 1380 px.
PANEL_SIZE = (4.6, 2.9)
#: Print size of a three-panel figure (one column of the paper), inches.
STACK_SIZE = (4.6, 6.6)

#: The paper's colour coding, one colour per ``p0 = 3.50, 3.55, ...`` (Fig. 2 caption:
#: "black, red, green ... orange curves downwards; curve for p0* = 3.85 in purple"; the
#: order is xmgrace's default palette).  Grace's pure yellow, light grey and light green are
#: darkened to stay legible on white; 4.05 and 4.10 (Fig. 1a) continue the palette.
PAPER_COLOURS = ("#000000", "#e41a1c", "#1a9e1a", "#1f3fd6", "#9c8600", "#a0522d", "#7f7f7f",
                 "#8b00c9", "#00a8b5", "#e600e6", "#ff8c00", "#4b0082", "#800040")
_P0_FIRST, _P0_STEP = 3.50, 0.05


def p0_colour(p0: float) -> str:
    """Return the paper's colour for the curves of one target shape index.

    Parameters
    ----------
    p0 : float
        Target shape index, dimensionless: one of ``3.50, 3.55, ..., 4.10``.

    Returns
    -------
    str
        Hex colour (Fig. 2 of the paper: 3.50 black, 3.55 red, 3.60 green, ...,
        3.85 = p0* purple, ..., 4.00 orange).

    Raises
    ------
    ValueError
        If ``p0`` is not on that grid.
    """
    k = (float(p0) - _P0_FIRST) / _P0_STEP
    index = int(round(k)) if np.isfinite(k) else -1
    if abs(k - index) > 1e-6 or not 0 <= index < len(PAPER_COLOURS):
        raise ValueError(f"p0 = {p0!r} has no paper colour: p0 must be one of 3.50, 3.55, "
                         f"..., {_P0_FIRST + _P0_STEP * (len(PAPER_COLOURS) - 1):.2f}")
    return PAPER_COLOURS[index]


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


def figure_data(n: int = 2001, solver=None, strain: float = 10.0) -> list[Panel]:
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
    runs = [Startup(1e-6, strain, n).run(TissueModel(p0=p0), **opts) for p0 in FIG1_P0]
    panels.append(Panel("fig1a_stress_strain", r"Fig. 1a: $\dot\gamma = 10^{-6}$",
                        xlabel=STRAIN, ylabel=STRESS,
                        **_curves("strain", runs[0].strain, FIG1_P0,
                                  [r.shear_stress for r in runs])))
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
    runs = [Startup(1e-3, strain, n).run(TissueModel(p0=p0), **opts) for p0 in FIG2_P0]
    for key, label, get in (("stress", STRESS, lambda r: r.shear_stress),
                            ("orientation", ORIENTATION, lambda r: r["orientation"][:, 0, 1]),
                            ("perimeter", PERIMETER, lambda r: r["perimeter"])):
        panels.append(Panel(f"fig2_{key}", r"Fig. 2 (right): $\dot\gamma = 10^{-3}$",
                            xlabel=STRAIN, ylabel=label,
                            **_curves("strain", runs[0].strain, FIG2_P0,
                                      [get(r) for r in runs])))
    # Fig. 3, right: flow curves
    curves = [FlowCurve(RATES).run(TissueModel(p0=p0)) for p0 in FIG2_P0]
    for key, label, get in (("stress", STRESS, lambda f: f.shear_stress),
                            ("orientation", ORIENTATION, lambda f: f["orientation"][:, 0, 1]),
                            ("perimeter", PERIMETER, lambda f: f["perimeter"])):
        panels.append(Panel(f"fig3_{key}", "Fig. 3 (right): steady state",
                            xlabel=RATE, ylabel="steady " + label, logx=True, logy=True,
                            **_curves("rate", RATES, FIG2_P0, [get(f) for f in curves])))
    return panels


def protocol_data() -> list[Panel]:
    """Compute the panels of the protocols the paper does not study, on the tissue model.

    Returns
    -------
    list of Panel
        Creep, planar extension, step strain, cessation and oscillatory shear, each for a
        solid (``p0 = 3.70``) and a liquid (``p0 = 4.00``).
    """
    from .protocols import (
        AmplitudeSweep,
        Cessation,
        Creep,
        ExtensionalFlowCurve,
        Oscillatory,
        PlanarExtension,
        StepStrain,
    )
    from .protocols.extension import extensional_viscosity

    panels = []
    # creep below and above the yield stress: colour = p0, line style = S0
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


def _draw(ax, panel: Panel) -> list:
    """Draw one panel's curves on ``ax``; return the line handles."""
    x_name, *names = panel.columns
    x = panel.columns[x_name]
    handles = []
    for i, name in enumerate(names):
        p0 = panel.p0.get(name)
        colour = p0_colour(p0) if p0 is not None else ("C0", "C3", "C2")[i % 3]
        (line,) = ax.plot(x, panel.columns[name], (panel.style or {}).get(name, "-"),
                          color=colour, lw=1.1, label=panel.labels.get(name, name))
        handles.append(line)
    if panel.logx:
        ax.set_xscale("log")
        _log_axis(ax.xaxis, [x])
    if panel.logy:
        ax.set_yscale("log")
        _log_axis(ax.yaxis, [panel.columns[name] for name in names])
    ax.set_ylabel(panel.ylabel)
    return handles


def _legend(ax, handles: list, title: str) -> None:
    """One legend to the right of ``ax``, outside the axes (never over the data).

    Entries are plain text under a mathtext title (``$p_0$``): mathtext entries would each
    be parsed afresh for every panel.
    """
    if len(handles) > 1:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  borderaxespad=0.0, frameon=False, fontsize=6.5, title_fontsize=7,
                  handlelength=2.2, title=title or None, alignment="left")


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
        handles = _draw(ax, panel)
        ax.set_xlabel(panel.xlabel)
        ax.set_title(panel.title)
        _legend(ax, handles, panel.legend_title)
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
            handles = _draw(ax, panel)
            if "\n" not in panel.ylabel:                       # two lines when stacked
                ax.set_ylabel(panel.ylabel.replace(" (", "\n(", 1))
            ax.set_title(f"({letter})", loc="left", fontweight="bold")
            if not sharex or ax is axes[-1]:
                ax.set_xlabel(panel.xlabel)
            if not sharex or ax is axes[0]:          # shared curves: one legend, at the top
                _legend(ax, handles, panel.legend_title)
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
                  dpi: int = DEFAULT_DPI) -> list[Path]:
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
    paper = figure_data(n=n)
    for panel in paper + protocol_data():
        cols = panel.columns
        csv = out / f"{panel.name}.csv"
        np.savetxt(csv, np.column_stack(list(cols.values())), delimiter=",",
                   header=",".join(cols), comments="")
        image = out / f"{panel.name}.{fmt}"
        _save(plot_panel(panel), image, fmt, dpi)
        written += [csv, image]
    for stem, panels in layouts(paper).items():
        image = out / f"{stem}.{fmt}"
        _save(plot_stack(stem, panels), image, fmt, dpi)
        written.append(image)
    return written


def main(out: str | Path, n: int = 2001, fmt: str = "png", dpi: int = DEFAULT_DPI) -> None:
    """Console entry: write the figures and say where and how long.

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
    written = write_figures(out, n=n, fmt=fmt, dpi=dpi)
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
