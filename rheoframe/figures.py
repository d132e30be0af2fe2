"""The main job: the continuum half of the paper's figures, as PNG + CSV per panel.

* Fig. 1 (``gd = 1e-6``, the quasistatic limit): stress vs strain for ``p0 = 3.80..4.10``;
  the linear modulus ``G0`` and the stiffening strain ``gamma_c`` (first strain where the
  stress exceeds ``1e-5``) vs ``p0``; the steady stress vs ``p0``.
* Fig. 2, right column (``gd = 1e-3``, ``p0 = 3.50..4.00``): stress, ``sigma_xy`` and ``p``
  vs strain.
* Fig. 3, right column: steady stress, ``sigma_xy`` and ``p`` vs rate.

Beyond the paper (:func:`protocol_data`): every other protocol on the tissue model, for a
solid (``p0 = 3.70``) and a liquid (``p0 = 4.00``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .flow import Flow
from .models import TissueModel
from .protocols import FlowCurve, Startup

__all__ = ["Panel", "figure_data", "protocol_data", "write_figures", "GAMMA_C_LEVEL"]

GAMMA_C_LEVEL = 1e-5
FIG1_P0 = np.round(np.arange(3.80, 4.1001, 0.05), 2)
FIG1B_P0 = np.round(np.arange(3.60, 4.1201, 0.02), 2)
FIG2_P0 = np.round(np.arange(3.50, 4.0001, 0.05), 2)
RATES = np.logspace(-6, 1, 71)


@dataclass
class Panel:
    """One panel: named columns (first is the x axis) and how to draw them."""

    name: str
    title: str
    columns: dict
    xlabel: str
    ylabel: str
    logx: bool = False
    logy: bool = False
    style: dict | None = None


def _curves(x_name, x, p0s, ys):
    cols = {x_name: x}
    cols.update({f"p0={p0:.2f}": y for p0, y in zip(p0s, ys, strict=True)})
    return cols


def figure_data(n: int = 2001, solver=None, strain: float = 10.0) -> list[Panel]:
    """Compute every panel (no plotting).

    Parameters
    ----------
    n : int
        Outputs per startup curve.
    solver : Solver, optional
        Integrator (default: :class:`~rheoframe.solvers.Rosenbrock`).
    strain : float
        Final strain of the startup curves.
    """
    opts = {} if solver is None else {"solver": solver}
    panels = []
    # Fig. 1: slow shear
    runs = [Startup(1e-6, strain, n).run(TissueModel(p0=p0), **opts) for p0 in FIG1_P0]
    panels.append(Panel("fig1a_stress_strain", "Fig. 1a: gd = 1e-6",
                        _curves("strain", runs[0].strain, FIG1_P0,
                                [r.shear_stress for r in runs]), "strain", "shear stress"))
    g0, gc = [], []
    for p0 in FIG1B_P0:
        m = TissueModel(p0=p0)
        g0.append(m.tangent_modulus(Flow.simple_shear(1e-6))[0, 1])
        r = Startup(1e-6, strain, 2, threshold=GAMMA_C_LEVEL, stop_at_threshold=True).run(
            m, **opts)
        gc.append(r.info["events"]["shear_stress"]["strain"])
    panels.append(Panel("fig1b_modulus_critical_strain", "Fig. 1b: G0 (dashed), gamma_c",
                        {"p0": FIG1B_P0, "G0": np.array(g0), "gamma_c": np.array(gc)},
                        "p0", "G0, gamma_c", style={"G0": "--"}))
    steady = [FlowCurve([1e-6]).run(TissueModel(p0=p0)).shear_stress[0] for p0 in FIG1B_P0]
    panels.append(Panel("fig1c_steady_stress", "Fig. 1c: steady stress, gd = 1e-6",
                        {"p0": FIG1B_P0, "steady_stress": np.array(steady)}, "p0",
                        "steady shear stress"))
    # Fig. 2, right: startup at gd = 1e-3
    runs = [Startup(1e-3, strain, n).run(TissueModel(p0=p0), **opts) for p0 in FIG2_P0]
    for key, label, get in (("stress", "shear stress", lambda r: r.shear_stress),
                            ("orientation", "sigma_xy", lambda r: r["orientation"][:, 0, 1]),
                            ("perimeter", "p", lambda r: r["perimeter"])):
        panels.append(Panel(f"fig2_{key}", f"Fig. 2 (right): {label}, gd = 1e-3",
                            _curves("strain", runs[0].strain, FIG2_P0, [get(r) for r in runs]),
                            "strain", label))
    # Fig. 3, right: flow curves
    curves = [FlowCurve(RATES).run(TissueModel(p0=p0)) for p0 in FIG2_P0]
    for key, label, get in (("stress", "steady shear stress", lambda f: f.shear_stress),
                            ("orientation", "steady sigma_xy",
                             lambda f: f["orientation"][:, 0, 1]),
                            ("perimeter", "steady p", lambda f: f["perimeter"])):
        panels.append(Panel(f"fig3_{key}", f"Fig. 3 (right): {label}",
                            _curves("rate", RATES, FIG2_P0, [get(f) for f in curves]),
                            "shear rate", label, logx=True, logy=True))
    return panels


PROTOCOL_P0 = (3.70, 4.00)


def protocol_data() -> list[Panel]:
    """Panels of the protocols the paper does not study, on the tissue model."""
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
    # creep below and above the yield stress
    cols = {}
    for p0 in PROTOCOL_P0:
        model = TissueModel(p0=p0)
        for fraction in (0.5, 1.1, 2.0):
            creep = Creep(fraction * model.yield_stress, 1e3, n=101, decades=7)
            cols.setdefault("time", creep.times()[1:])
            cols[f"p0={p0:.2f} S0={fraction:g} Sigma_Y"] = creep.rate(creep.run(model))[1:]
    panels.append(Panel("creep_rate", "Creep: shear rate at S0 = (0.5, 1.1, 2) Sigma_Y", cols,
                        "time", "shear rate", logx=True, logy=True))
    # planar extension: steady eta_P, Trouton ratio (critical rate e_c = (beta - 1)/tau0 = 1)
    rates = np.geomspace(1e-6, 0.99, 71)
    ext = [ExtensionalFlowCurve(rates).run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]
    shear = [FlowCurve(2 * rates).run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]  # same |D|
    eta = [extensional_viscosity(f) for f in ext]
    trouton = [h * 2 * rates / s.shear_stress for h, s in zip(eta, shear, strict=True)]
    for key, label, ys in (("viscosity", "eta_P = (S_xx - S_yy)/e", eta),
                           ("trouton", "eta_P(e)/eta_S(2e)", trouton)):
        panels.append(Panel(f"extension_{key}", f"Planar extension: {label}",
                            _curves("rate", rates, PROTOCOL_P0, ys), "extension rate e", label,
                            logx=True, logy=True))
    runs = [PlanarExtension(1e-3, 5.0, 1001).run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]
    panels.append(Panel("extension_startup", "Planar extension startup, e = 1e-3",
                        _curves("strain", runs[0].strain, PROTOCOL_P0,
                                [r.normal_stress_difference for r in runs]),
                        "Hencky strain", "N = S_xx - S_yy"))
    # step strain: G(t, g0) for small and large steps
    amplitudes = (0.01, 0.1, 1.0)
    steps = {(p0, g0): StepStrain(g0, 20.0, n=121) for p0 in PROTOCOL_P0 for g0 in amplitudes}
    G = {f"p0={p0:.2f} g0={g0:g}": s.relaxation_modulus(s.run(TissueModel(p0=p0)))[1:]
         for (p0, g0), s in steps.items()}
    t = steps[PROTOCOL_P0[0], amplitudes[0]].times()[1:]               # shared grid, t > 0
    panels.append(Panel("step_strain_modulus", "Step strain: G(t, g0)", {"time": t, **G},
                        "time", "G(t, g0)", logx=True))
    # cessation after steady shear
    stop = Cessation(0.1, None, 500.0, n=121)
    runs = [stop.run(TissueModel(p0=p0)) for p0 in PROTOCOL_P0]
    for key, get in (("shear stress", lambda r: r.shear_stress[1:]),
                     ("p", lambda r: r["perimeter"][1:])):
        panels.append(Panel(f"cessation_{key.split()[-1]}", f"Cessation at gd = 0.1: {key}",
                            _curves("time", stop.times()[1:], PROTOCOL_P0,
                                    [get(r) for r in runs]),
                            "time since stop", key, logx=True))
    models = [TissueModel(p0=p0) for p0 in PROTOCOL_P0]
    loops = [Oscillatory(1.0, 1.0).run(m).response for m in models]
    cols = {"strain": loops[0].strain}
    cols.update({f"p0={m.p0:.2f}": r.shear_stress for m, r in zip(models, loops, strict=True)})
    panels.append(Panel("oscillatory_lissajous", "LAOS: g0 = 1, w = 1 (last period)", cols,
                        "strain", "shear stress"))
    amplitudes = np.logspace(-2, 0.5, 12)
    sweeps = [AmplitudeSweep(amplitudes, frequency=1.0).run(m) for m in models]
    cols = {"amplitude": amplitudes}
    for m, sw in zip(models, sweeps, strict=True):
        cols[f"G'_p0={m.p0:.2f}"] = sw.storage_modulus
        cols[f"G''_p0={m.p0:.2f}"] = sw.loss_modulus
    panels.append(Panel("oscillatory_amplitude_sweep", "LAOS amplitude sweep, w = 1", cols,
                        "strain amplitude", "G', G''", logx=True, logy=True,
                        style={k: "--" for k in cols if k.startswith("G''")}))
    return panels


def _plot(panel: Panel, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_name, *names = panel.columns
    x = panel.columns[x_name]
    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    fig.subplots_adjust(left=0.16, right=0.97, bottom=0.14, top=0.91)
    colors = plt.cm.viridis(np.linspace(0, 0.95, max(len(names), 1)))
    for color, name in zip(colors, names, strict=True):
        style = (panel.style or {}).get(name, "-")
        ax.plot(x, panel.columns[name], style, color=color, lw=1.2, label=name)
    ax.set_xlabel(panel.xlabel)
    ax.set_ylabel(panel.ylabel)
    ax.set_title(panel.title, fontsize=9)
    from matplotlib.ticker import NullLocator

    if panel.logx:
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(NullLocator())      # minor log ticks cost ~0.1 s a panel
    if panel.logy:
        ax.set_yscale("log")
        ax.yaxis.set_minor_locator(NullLocator())
    ax.legend(fontsize=6, ncol=2, frameon=False, loc="upper right")   # "best" costs seconds
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_figures(out: str | Path, n: int = 2001) -> list[Path]:
    """Compute, then write ``<panel>.csv`` and ``<panel>.png`` under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for panel in figure_data(n=n) + protocol_data():
        cols = panel.columns
        csv = out / f"{panel.name}.csv"
        np.savetxt(csv, np.column_stack(list(cols.values())), delimiter=",",
                   header=",".join(cols), comments="")
        png = out / f"{panel.name}.png"
        _plot(panel, png)
        written += [csv, png]
    return written


def main(out: str | Path, n: int = 2001) -> None:
    """Console entry: write the figures and say where and how long."""
    start = time.perf_counter()
    written = write_figures(out, n=n)
    print(f"wrote {len(written)} files ({len(written) // 2} panels, PNG + CSV) to "
          f"{Path(out).resolve()} in {time.perf_counter() - start:.2f} s")


def _run(args) -> None:
    main(args.out, n=args.n)


def add_subparser(subparsers):
    """Add the ``figures`` subcommand to the ``rheoframe`` command line."""
    fig = subparsers.add_parser("figures", help="reproduce the paper's continuum figures "
                                "(PNG + CSV)")
    fig.add_argument("--out", default="figures", help="output directory (default: figures)")
    fig.add_argument("--n", type=int, default=2001, help="outputs per startup curve")
    fig.set_defaults(func=_run)
    return fig
