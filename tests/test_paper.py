"""rheoframe paper: steady windows, the rigidity transition, the vertex -> continuum fit."""

from __future__ import annotations

import json

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.apps.paper import (
    PAPER_VALUES,
    PaperSettings,
    fit_continuum,
    p0_colour,
    rigidity_transition,
    steady_mean,
    table,
)
from rheoframe.fit import result_columns


def _ar1(rng, n, phi, sigma):
    x = np.empty(n)
    x[0] = rng.normal() * sigma / np.sqrt(1 - phi**2)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + sigma * rng.normal()
    return x


def test_steady_mean_removes_transient_and_reports_honest_errors():
    """Overshoot transient (0.5 e^{-t/15}) + AR(1) noise (integrated autocorrelation
    ~9 samples): the transient is cut (a mean over everything would be biased by ~8 errors)
    and over 60 seeds the mean squared deviation matches the mean squared reported error."""
    dev, err2, starts = [], [], []
    for seed in range(60):
        rng = np.random.default_rng(seed)
        t = np.arange(300)
        series = 0.3 + 0.5 * np.exp(-t / 15.0) + _ar1(rng, 300, 0.8, 0.01)
        mean, err, t0 = steady_mean(series)
        dev.append(mean - 0.3)
        err2.append(err**2)
        starts.append(t0)
    ratio = np.mean(np.square(dev)) / np.mean(err2)
    assert 0.6 < ratio < 1.6, ratio
    assert abs(np.mean(dev)) < 0.5 * np.sqrt(np.mean(err2))     # no leftover transient bias
    assert min(starts) > 30                        # 0.5 e^{-t/15} > 0.01 until t ~ 59


def test_rigidity_transition_two_ways():
    """Rest shape index max(p0, p*) + noise and a modulus G0 = 0.9 (p* - p0): both estimates
    give p*."""
    rng = np.random.default_rng(0)
    p0s = np.round(np.arange(3.5, 4.01, 0.05), 2)
    data = {"rest": {p: (max(p, 3.86) + 0.002 * rng.normal(), 0.002) for p in p0s},
            "g0": {p: max(0.9 * (3.86 - p), 0.0) + 0.002 * rng.normal() for p in p0s}}
    est = rigidity_transition(data)
    assert abs(est["from_rest_shape"] - 3.86) < 0.01
    assert abs(est["from_modulus"] - 3.86) < 0.01


def test_paper_colours_and_settings():
    """The colours of rheoframe figures (one map, rheoframe.apps.palette): the paper's at its
    p0, and p0 off the paper's grid neither rounded nor clipped onto it."""
    from rheoframe.apps import palette

    assert [p0_colour(p) for p in (3.5, 3.55, 3.6, 3.85, 4.0)] == [
        palette.PAPER_COLOURS[i] for i in (0, 1, 2, 7, 10)]
    assert p0_colour(3.62) not in (p0_colour(3.60), p0_colour(3.65))
    assert p0_colour(3.3) != p0_colour(3.4) != p0_colour(3.5)
    assert p0_colour(4.3) != p0_colour(4.2) != p0_colour(4.1)
    quick = PaperSettings.quick()
    assert quick.cells == 64 and quick.seeds == 2 and 1e-3 in quick.all_rates
    full = PaperSettings()
    assert full.cells == 4096 and len(full.p0s) == 11 and full.strain == 10.0
    with pytest.raises(ValueError, match="cells"):
        PaperSettings(cells=4)
    with pytest.raises(ValueError, match="p0s"):
        PaperSettings(p0s=(3.7,))


def _synthetic_vertex(true: dict, scale: float, settings: PaperSettings, seed: int = 0):
    """'Vertex' data made by the continuum model itself, with a known orientation scale and
    noise of 1 % of each observable's range: the loop must give the parameters back."""
    rng = np.random.default_rng(seed)
    names = ("shear_stress", "orientation_xy", "perimeter")
    data = {"startup": {}, "flow": {}, "rest": {}, "g0": {}}
    for p0 in settings.p0s:
        m = rf.models.TissueModel(p0=p0, **true)
        c = result_columns(rf.protocols.Startup(rate=settings.startup_rate,
                                                strain=settings.strain, n=settings.n).run(m))
        c["orientation_xy"] = scale * c["orientation_xy"]
        cur = {"strain": c["strain"]}
        for k in names:
            err = 0.01 * np.ptp(c[k]) * np.ones_like(c[k])
            cur[k] = (c[k] + err * rng.normal(size=err.size), err)
        data["startup"][p0] = cur
        rates = np.array(settings.all_rates)
        f = result_columns(rf.protocols.FlowCurve(rates).run(m))
        f["orientation_xy"] = scale * f["orientation_xy"]
        flow = {"rate": rates}
        for k in names:
            err = 0.01 * np.ptp(f[k]) * np.ones_like(f[k])
            flow[k] = (f[k] + err * rng.normal(size=err.size), err)
        data["flow"][p0] = flow
        data["rest"][p0] = (cur["perimeter"][0][0], cur["perimeter"][1][0])
        data["g0"][p0] = 0.0
    return data


@pytest.mark.parametrize("joint", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_vertex_to_continuum_fit_closes_the_loop(joint):
    """From continuum-generated 'vertex' data with C = 0.7 and orientation scale 0.2, the
    fit recovers every parameter: p0* from the rest states then the rest jointly (the
    paper's way), or all in one joint fit."""
    settings = PaperSettings.quick(strain=6.0, n=41, p0s=(3.6, 3.8, 4.0),
                                   rates=(1e-3, 1e-2, 1e-1), error_floor=0.0,
                                   joint_p0_star=joint)
    true = {"p0_star": 3.84, "alpha": 0.4, "beta": 2.2, "tau_p": 0.08, "C": 0.7}
    data = _synthetic_vertex(true, 0.2, settings)
    problem, result = fit_continuum(data, settings, starts=1)
    assert len(problem.datasets) == 6
    assert problem.fixed == ({"tau0": 1.0} if joint else
                             {"tau0": 1.0, "p0_star": pytest.approx(3.84, abs=0.02)})
    assert result.names[0] == "p0_star"
    for name, value in {**true, "orientation_scale": 0.2}.items():
        v, e = result[name]
        assert abs(v - value) < 4 * e + 1e-3 * value, (name, v, value, e)
    text = table(result, {"from_rest_shape": 3.84}, settings)
    assert "| p0_star |" in text and "| tau0 | 1 (fixed) |" in text
    assert str(PAPER_VALUES["alpha"]) in text


def test_rest_state_transition_error():
    """Hockey-stick fit of the rest states: value, and the error sum_{p0 < p*} 1/e^2."""
    from rheoframe.apps.paper import rest_state_transition

    p0s = (3.5, 3.6, 3.7, 3.8, 3.9, 4.0)
    data = {"rest": {p: (max(p, 3.86), 0.004) for p in p0s}}
    est = rest_state_transition(data, error_floor=0.0)
    assert est["value"] == pytest.approx(3.86, abs=1e-5)
    assert est["error"] == pytest.approx(0.004 / np.sqrt(4), rel=1e-6)


@pytest.mark.slow
def test_paper_end_to_end_tiny(tmp_path):
    """The whole loop through the sweep engine and the CLI at toy size."""
    pytest.importorskip("rheoframe.sweep")
    from rheoframe.apps.cli import main

    out = tmp_path / "paper"
    argv = ["paper", "--quick", "--cells", "16", "--seeds", "2", "--strain", "2", "--n", "21",
            "--p0", "3.6,3.95", "--rates", "0.03,0.1", "--startup-rate", "0.1",
            "--workers", "1", "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    result = json.loads((out / "parameters.json").read_text())
    assert set(result) == {"parameters", "correlation", "reduced_chi2", "dof", "n_points"}
    assert {"p0_star", "alpha", "beta", "tau_p", "C", "orientation_scale"} <= set(
        result["parameters"])
    for name in ("fig2_startup.png", "fig3_flow_curves.png", "table.md", "report.txt"):
        assert (out / name).stat().st_size > 0
    summary = json.loads((out / "paper.json").read_text())
    assert summary["store"]["done"] == summary["store"]["total"] == 2 * 2 * 2


def test_side_by_side_figures_mark_the_coinciding_continuum_curves(tmp_path, monkeypatch):
    """The fitted continuum's orientation does not depend on p0: its curves coincide and
    the panel says so; the vertex column and the distinct curves are drawn plainly."""
    import matplotlib.pyplot as plt

    from rheoframe.apps.paper import plot_side_by_side

    x = np.linspace(0.0, 2.0, 21)
    rates = np.array([1e-3, 1e-2, 1e-1])
    p0s = (3.6, 3.95)

    def columns(grid, name, p0, err):
        stress = (4.0 - p0) * (1 + grid)
        cols = {name: grid, "shear_stress": stress, "orientation_xy": grid / (1 + grid),
                "perimeter": max(p0, 3.85) + grid}
        return {k: (v, err * np.ones_like(v)) if k != name and err else v
                for k, v in cols.items()}

    data = {"startup": {p: columns(x, "strain", p, 0.01) for p in p0s},
            "flow": {p: columns(rates, "rate", p, 0.01) for p in p0s}}
    startup = {p: columns(x, "strain", p, 0.0) for p in p0s}
    flow = {p: columns(rates, "rate", p, 0.0) for p in p0s}
    figs = []
    monkeypatch.setattr(plt, "close", figs.append)
    settings = PaperSettings.quick(p0s=p0s, cells=16, seeds=2)
    paths = plot_side_by_side(data, startup, flow, settings, tmp_path)
    assert [p.name for p in paths] == ["fig2_startup.png", "fig3_flow_curves.png"]
    assert all(p.stat().st_size > 0 for p in paths)
    for fig in figs:
        axes = np.array(fig.axes).reshape(3, 2)
        stress, orientation = axes[0, 1], axes[1, 1]
        legend = orientation.get_legend()
        assert [t.get_text() for t in legend.get_texts()] == ["all 2 coincide"]
        assert stress.get_legend() is None                    # distinct: drawn plainly
        colours = {line.get_color() for line in orientation.get_lines()}
        assert colours == {p0_colour(p) for p in p0s}


# --- issue 17: the compact record, refits from it, the finite-size study -----------------

def _toy_data_dir(tmp_path):
    from rheoframe.apps.paper_data import save_data

    settings = PaperSettings.quick(strain=4.0, n=21, p0s=(3.6, 4.0), rates=(1e-2, 1e-1),
                                   startup_rate=1e-2)
    data = _synthetic_vertex({"p0_star": 3.84, "alpha": 0.4, "beta": 2.2, "tau_p": 0.08,
                              "C": 0.7}, 0.2, settings)
    data["rest"] = {p: (v, 0.003) for p, (v, _) in data["rest"].items()}
    save_data(data, settings, tmp_path / "data", {"cpu_hours": 0.5, "runs": 8})
    return data, settings


def test_data_files_round_trip_exactly(tmp_path):
    from rheoframe.apps.paper_data import load_data

    data, settings = _toy_data_dir(tmp_path)
    loaded, saved, cost = load_data(tmp_path / "data")
    assert saved == settings and cost == {"cpu_hours": 0.5, "runs": 8}
    assert list(loaded["startup"]) == list(data["startup"])         # the fit's order
    for kind, axis in (("startup", "strain"), ("flow", "rate")):
        for p0, cur in data[kind].items():
            np.testing.assert_array_equal(loaded[kind][p0][axis], cur[axis])
            for name in ("shear_stress", "orientation_xy", "perimeter"):
                for a, b in zip(loaded[kind][p0][name], cur[name], strict=True):
                    np.testing.assert_array_equal(a, b)
    assert loaded["rest"] == data["rest"] and loaded["g0"] == data["g0"]


def test_refit_from_data_alone_and_the_finite_size_record(tmp_path):
    """``run_paper(None, out, from_data=DIR)`` needs no store; its record in the study has the
    issue's keys, and the misfit shares add up to the chi-square of the fit."""
    from rheoframe.apps.finite_size import entry, plot_study, write_study
    from rheoframe.apps.paper import run_paper

    _toy_data_dir(tmp_path)
    summary = run_paper(None, tmp_path / "out", from_data=tmp_path / "data")
    assert summary["store"] is None and summary["cost"]["cpu_hours"] == 0.5
    assert (tmp_path / "out" / "data" / "flow.csv").read_text() == (
        tmp_path / "data" / "flow.csv").read_text()
    record = entry(tmp_path / "out")
    assert {"n_cells", "seeds", "p0", "rates", "strain", "t1_rule", "scheme", "cpu_hours",
            "parameters", "reduced_chi2"} <= set(record)
    assert record["t1_rule"] == "energy" and record["scheme"] == "rkc"
    assert set(record["parameters"]) == {"p0_star", "alpha", "beta", "tau_p", "C",
                                         "orientation_scale"}
    fitted = json.loads((tmp_path / "out" / "parameters.json").read_text())
    misfit = record["misfit"]
    # the curves' residual files hold all but the rest-state points (one per p0)
    total = fitted["reduced_chi2"] * fitted["dof"]
    assert misfit["chi2"] + misfit["rest_states_chi2"] == pytest.approx(total, rel=1e-12)
    assert 0 <= misfit["rest_states_chi2"] < 0.05 * total
    for part in ("by_curve", "by_observable", "by_p0"):
        assert sum(misfit[part].values()) == pytest.approx(1.0, abs=1e-3)
    path = write_study([record], tmp_path / "finite_size.json")
    assert json.loads(path.read_text())["runs"][0]["n_cells"] == 64
    assert plot_study([record], tmp_path / "fs.png").stat().st_size > 0


def test_paper_settings_are_checked_before_any_work(tmp_path, capsys):
    """Issue 16 item 13: ``--orientation foo`` failed only after every vertex run."""
    from rheoframe.apps.cli import main

    with pytest.raises(ValueError, match="orientation must be one of"):
        PaperSettings.quick(orientation="foo")
    with pytest.raises(TypeError, match="seeds must be an integer"):
        PaperSettings.quick(seeds=True)
    with pytest.raises(ValueError, match="rates = inf"):
        PaperSettings.quick(rates=(np.inf,))
    with pytest.raises(ValueError, match=r"grid point .*t1_rule"):
        PaperSettings.quick(extra={"t1_rule": "sometimes"})
    out = tmp_path / "o"
    assert main(["paper", "--quick", "--orientation", "foo", "--out", str(out)]) == 2
    assert "orientation must be one of" in capsys.readouterr().err
    assert not (out / "store").exists()
    assert main(["paper", "--from-data", str(tmp_path), "--cells", "64", "--out",
                 str(out)]) == 2


def test_refit_variants_recover_the_truth_and_resume(tmp_path, monkeypatch):
    """On continuum-made data every subset of the data gives the true parameters back (within
    errors), holding alpha, beta, tau_p at other values raises the reduced chi-square far
    above 1, finished variants are not refitted, and an unknown name is refused."""
    from dataclasses import replace

    from rheoframe.apps import paper_variants
    from rheoframe.apps.paper_data import save_data
    from rheoframe.apps.paper_variants import refit_variants, table

    data, settings = _toy_data_dir(tmp_path)
    # rest states without noise: stage one gives p0* = 3.84 exactly, so the errors of the
    # joint fit (which take p0* as known) are the whole uncertainty; no error floor, so the
    # weights are the noise's and the errors honest
    data["rest"] = {p: (max(p, 3.84), 0.003) for p in data["rest"]}
    save_data(data, replace(settings, error_floor=0.0), tmp_path / "data",
              {"cpu_hours": 0.5, "runs": 8})
    true = {"alpha": 0.4, "beta": 2.2, "tau_p": 0.08, "C": 0.7}
    names = ["no_orientation", "startup_only", "paper_alpha_beta_tau_p"]
    records = refit_variants(tmp_path / "data", tmp_path / "v.json", names, starts=1)
    assert list(records) == names
    for name in ("no_orientation", "startup_only"):
        fitted = records[name]["parameters"]
        assert ("orientation_scale" in fitted) == (name == "startup_only")
        for k, value in true.items():
            v, e = fitted[k]["value"], fitted[k]["error"]
            assert abs(v - value) < 4 * e + 1e-3 * value, (name, k, v, value, e)
        assert records[name]["reduced_chi2"] < 2.0
    held = records["paper_alpha_beta_tau_p"]
    assert not {"alpha", "beta", "tau_p"} & set(held["parameters"])
    assert held["reduced_chi2"] > 10.0
    assert "0.36 (held)" in table(records)

    def refit(*args, **kwargs):
        raise AssertionError("a finished variant was refitted")

    monkeypatch.setattr(paper_variants, "fit_continuum", refit)
    assert refit_variants(tmp_path / "data", tmp_path / "v.json", names) == records
    with pytest.raises(ValueError, match="unknown variant"):
        refit_variants(tmp_path / "data", tmp_path / "v.json", ["no_such"])


@pytest.mark.slow
def test_a_subset_of_the_data_is_the_record_of_a_run_of_that_subset(tmp_path):
    """``subset_data`` of a run's files equals, byte for byte, the files of a second run of
    only those ``p0`` and rates (each curve is one point's seed average)."""
    from rheoframe.apps.paper import collect
    from rheoframe.apps.paper_data import save_data, subset_data, sweep_cost
    from rheoframe.sweep import open as open_store

    full = PaperSettings.quick(cells=16, seeds=2, strain=2.0, n=21, p0s=(3.6, 3.8, 3.95),
                               rates=(0.03, 0.1), startup_rate=0.1)
    part = PaperSettings.quick(cells=16, seeds=2, strain=2.0, n=21, p0s=(3.6, 3.95),
                               rates=(0.1,), startup_rate=0.1)
    for name, settings in (("full", full), ("part", part)):
        settings.sweep().run(tmp_path / name / "store", workers=1, progress=False)
        store = open_store(tmp_path / name / "store")
        save_data(collect(store, settings), settings, tmp_path / name / "data",
                  sweep_cost(store))
    subset_data(tmp_path / "full" / "data", tmp_path / "subset", part.p0s, part.rates)
    for name in ("startup.csv", "flow.csv", "rest.csv"):
        assert (tmp_path / "subset" / name).read_bytes() == (
            tmp_path / "part" / "data" / name).read_bytes(), name
    settings = json.loads((tmp_path / "subset" / "settings.json").read_text())
    assert settings["settings"] == json.loads(
        (tmp_path / "part" / "data" / "settings.json").read_text())["settings"]
    assert settings["cost"]["subset_of"] == str(tmp_path / "full" / "data")


def test_a_subset_names_what_the_data_do_not_hold(tmp_path):
    from rheoframe.apps.paper_data import load_data, subset_data

    _toy_data_dir(tmp_path)
    with pytest.raises(ValueError, match=r"p0s: \[3\.7\] not in"):
        subset_data(tmp_path / "data", tmp_path / "sub", (3.6, 3.7), (0.1,))
    with pytest.raises(ValueError, match=r"rates: \[0\.003\] not in"):
        subset_data(tmp_path / "data", tmp_path / "sub", (3.6, 4.0), (0.003,))
    subset_data(tmp_path / "data", tmp_path / "sub", (4.0, 3.6), (0.1,))
    data, settings, cost = load_data(tmp_path / "sub")
    assert list(data["startup"]) == [3.6, 4.0]       # the fit's order, as written
    assert settings.p0s == (4.0, 3.6) and settings.all_rates == [0.01, 0.1]
    assert cost == {"subset_of": str(tmp_path / "data"), "cpu_hours_of_all": 0.5}


def test_the_grid_label_tells_the_papers_grid_from_a_reduced_one():
    from dataclasses import asdict

    from rheoframe.apps.finite_size import grid_label
    from rheoframe.apps.paper import PAPER_P0S, PAPER_RATES

    paper = {"p0s": list(PAPER_P0S), "rates": list(PAPER_RATES), "startup_rate": 1e-3,
             "seeds": 3, "strain": 10.0}
    assert grid_label(paper) == "paper"
    assert grid_label({**paper, "seeds": 2}) == "11 p0 x 7 rates, strain 10"
    assert grid_label({**paper, "rates": [1e-3]}) == "11 p0 x 1 rate, strain 10"
    assert (grid_label({**paper, "rates": [3e-3, 1e-2], "startup_rate": 3e-3})
            == "11 p0 x 2 rates, strain 10, startup at 0.003")
    quick = asdict(PaperSettings.quick())
    assert grid_label(quick) == "6 p0 x 3 rates, strain 6"
