"""Data in: files, frames and results; bad data is rejected naming the file and column."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import rheoframe as rf
import rheoframe.fit as rff


def _frame(n=11):
    x = np.linspace(0.0, 2.0, n)
    return pd.DataFrame({"strain": x, "time": x / 0.1, "shear_stress": 0.5 * x,
                         "shear_stress_error": np.full(n, 0.01), "perimeter": 3.9 + 0 * x,
                         "perimeter_error": np.full(n, 0.002)})


@pytest.mark.parametrize("suffix", [".csv", ".tsv", ".txt", ".xlsx"])
def test_file_formats_round_trip(tmp_path, suffix):
    frame = _frame()
    path = tmp_path / f"startup{suffix}"
    if suffix == ".xlsx":
        frame.to_excel(path, index=False)
    else:
        frame.to_csv(path, index=False, sep={".csv": ",", ".tsv": "\t", ".txt": " "}[suffix])
    d = rff.load_dataset(path, "Startup", settings={"rate": 0.1}, fixed={"p0": 3.7})
    assert d.x_name == "strain" and d.label == "startup"
    assert list(d.observed) == ["shear_stress", "perimeter"]     # time is an axis
    assert list(d.errors) == ["shear_stress", "perimeter"]
    np.testing.assert_allclose(d.observed["shear_stress"], frame["shear_stress"], rtol=1e-14)


def _write(tmp_path, frame, name="bad.csv"):
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


@pytest.mark.parametrize("mutate, message", [
    (lambda f: f.assign(shear_stress=f.shear_stress.where(f.index != 3)),
     r"bad\.csv: column 'shear_stress' has 1 NaN .* row 3"),
    (lambda f: f.assign(shear_stress_error=f.shear_stress_error.where(f.index != 2, 0.0)),
     r"bad\.csv: column 'shear_stress_error' must be > 0; row 2"),
    (lambda f: f.assign(shear_stress_error=-f.shear_stress_error),
     r"bad\.csv: column 'shear_stress_error' must be > 0"),
    (lambda f: f.iloc[[0, 2, 1, 3, 4]],
     r"bad\.csv: column 'strain' is not sorted"),
    (lambda f: f.assign(strain=f.strain.where(f.index != 4, f.strain[3])),
     r"bad\.csv: column 'strain' has duplicate value"),
    (lambda f: f.drop(columns=["strain", "time"]),
     r"bad\.csv: missing x column; Startup data need one of \['strain', 'time'\]"),
    (lambda f: f.drop(columns=["shear_stress"]),
     r"bad\.csv: column 'shear_stress_error' has no observed column 'shear_stress'"),
    (lambda f: f.assign(perimeter=["a"] + [3.9] * (len(f) - 1)),
     r"bad\.csv: column 'perimeter' has a non-numeric value 'a' at row 0"),
])
def test_bad_data_is_rejected_naming_file_and_column(tmp_path, mutate, message):
    path = _write(tmp_path, mutate(_frame()))
    with pytest.raises(ValueError, match=message):
        rff.load_dataset(path, "Startup", settings={"rate": 0.1})


def test_missing_named_column_and_unknown_format(tmp_path):
    path = _write(tmp_path, _frame())
    with pytest.raises(ValueError, match=r"bad\.csv: missing column 'orientation_xy'"):
        rff.load_dataset(path, "Startup", columns=["orientation_xy"])
    other = tmp_path / "data.json"
    other.write_text("{}")
    with pytest.raises(ValueError, match=r"data\.json: unknown data format '\.json'"):
        rff.load_dataset(other, "Startup")
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        rff.load_dataset(tmp_path / "nope.csv", "Startup")
    with pytest.raises(ValueError, match="cannot be fitted"):
        rff.from_frame(_frame(), "Oscillatory")


def test_dataframe_and_result_sources():
    m = rf.models.TissueModel(p0=3.7)
    r = rf.protocols.Startup(rate=1e-3, strain=5.0, n=51).run(m)
    d = rff.from_result(r, ["shear_stress", "perimeter", "orientation_xy"], fixed={"p0": 3.7})
    assert d.protocol == "Startup" and d.settings == {"rate": 1e-3} and d.x_name == "strain"
    # a fit to the exact model output: residuals at rounding level, true values recovered
    res = rff.fit(rff.FitProblem("TissueModel", [d], ["alpha", "beta"],
                                 initial={"alpha": 0.3, "beta": 1.8}))
    np.testing.assert_allclose(res.values, [0.36, 2.0], rtol=1e-6)
    f = rf.protocols.FlowCurve(np.geomspace(1e-3, 1, 5)).run(m)
    frame = f.to_dataframe()
    frame["shear_stress"] = frame["stress_xy"]
    d2 = rff.from_frame(frame, "FlowCurve", columns=["shear_stress"])
    assert d2.x_name == "rate" and d2.source == "DataFrame"


def test_uniform_grid_subsets_run_on_the_protocol_grid():
    """Every other point of a uniform startup grid, offset from 0 by an odd step: the
    protocol runs on the finer grid and is sampled at the data's strains (same numbers as
    a direct run)."""
    m = rf.models.TissueModel(p0=3.7)
    full = rf.protocols.Startup(rate=1e-3, strain=4.0, n=41).run(m)
    x = full.strain[3::2]
    d = rff.Dataset("Startup", "strain", x, {"shear_stress": full.shear_stress[3::2]},
                    settings={"rate": 1e-3}, fixed={"p0": 3.7})
    g = d.grid()
    assert g.protocol.n == 40 and g.index.tolist() == list(range(3, 40, 2))   # 0..3.9
    np.testing.assert_allclose(g.run(m)["shear_stress"], full.shear_stress[3::2], rtol=1e-6,
                               atol=1e-9)


def test_settings_the_data_determine_are_refused():
    with pytest.raises(ValueError, match="settings.strain comes from the data"):
        rff.Dataset("Startup", "strain", np.linspace(0, 1, 5), {"shear_stress": np.zeros(5)},
                    settings={"rate": 1.0, "strain": 2.0}).grid()
    with pytest.raises(ValueError, match="settings.rates comes from the data"):
        rff.Dataset("FlowCurve", "rate", np.array([1.0, 2.0]), {"shear_stress": np.ones(2)},
                    settings={"rates": [1.0]}).grid()
    with pytest.raises(ValueError, match="need an x column from"):
        rff.Dataset("FlowCurve", "strain", np.array([1.0, 2.0]), {"shear_stress": np.ones(2)})


def test_frequency_sweep_fit_maxwell_saos():
    """SAOS of a UCM fluid, G' = G (w lam)^2 / (1 + (w lam)^2), G'' = G w lam / (1 + ...):
    a fit of both moduli recovers G and lam."""
    G, lam = 2.0, 0.5
    w = np.geomspace(0.3, 30.0, 5)
    wl = w * lam
    obs = {"storage_modulus": G * wl**2 / (1 + wl**2), "loss_modulus": G * wl / (1 + wl**2)}
    err = {k: 0.01 * v for k, v in obs.items()}
    d = rff.Dataset("FrequencySweep", "frequency", w, obs, err)
    res = rff.fit(rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"]))
    np.testing.assert_allclose(res.values, [G, lam], rtol=1e-4)
    assert res.reduced_chi2 < 1e-3      # exact data: chi2 ~ 0


class _FakeStore:
    """The part of a sweep store that from_store reads: ``results()`` in grid order."""

    path = "fake_store"

    def __init__(self, runs):
        self.runs = runs

    def results(self):
        yield from self.runs


def test_from_store_averages_over_seeds():
    """Two p0 x three 'seeds' (continuum runs at slightly different alpha): one data set per
    p0 with the seed mean, the standard error of the mean, and p0 fixed."""
    runs = []
    for p0 in (3.7, 3.9):
        for seed, alpha in enumerate((0.34, 0.36, 0.38)):
            r = rf.protocols.Startup(rate=1e-3, strain=3.0, n=31).run(
                rf.models.TissueModel(p0=p0, alpha=alpha))
            runs.append(({"p0": p0, "seed": seed}, r))
    found = rff.from_store(_FakeStore(runs), ["shear_stress", "perimeter"])
    assert [d.fixed for d in found] == [{"p0": 3.7}, {"p0": 3.9}]
    assert [d.label for d in found] == ["Startup_p03.7", "Startup_p03.9"]
    stack = np.stack([rff.result_columns(r)["perimeter"] for _, r in runs[:3]])
    np.testing.assert_allclose(found[0].observed["perimeter"], stack.mean(axis=0))
    sem = stack.std(axis=0, ddof=1) / np.sqrt(3)
    np.testing.assert_allclose(found[0].errors["perimeter"][1:], sem[1:], rtol=1e-12)
    assert found[0].settings == {"rate": 1e-3} and found[0].x_name == "strain"
    only = rff.from_store(_FakeStore(runs), ["shear_stress"], select={"p0": 3.9},
                          error_floor=0.05)
    assert len(only) == 1 and only[0].fixed == {"p0": 3.9}
    floor = 0.05 * np.ptp(only[0].observed["shear_stress"])
    assert np.all(only[0].errors["shear_stress"] >= floor * (1 - 1e-12))
    with pytest.raises(ValueError, match="no finished results match"):
        rff.from_store(_FakeStore(runs), ["shear_stress"], select={"p0": 3.5})


def test_default_columns_without_errors_or_not_model_outputs_are_left_out(tmp_path):
    """All columns by default: those without errors (when others have them) and those the
    model does not output are dropped, each with a warning naming file and column; named
    explicitly, a column the model does not output is an error."""
    frame = _frame().drop(columns="perimeter_error").assign(p0=3.7)
    path = _write(tmp_path, frame, "mixed.csv")
    with pytest.warns(UserWarning, match=r"mixed\.csv: column\(s\) \['perimeter', 'p0'\] "
                                         r"have no '<name>_error'"):
        d = rff.load_dataset(path, "Startup", settings={"rate": 0.1}, fixed={"p0": 3.7})
    assert list(d.observed) == ["shear_stress"]
    frame = _frame().drop(columns=["shear_stress_error", "perimeter_error"]).assign(p0=3.7)
    path = _write(tmp_path, frame, "extra.csv")
    d = rff.load_dataset(path, "Startup", settings={"rate": 0.1}, fixed={"p0": 3.7})
    with pytest.warns(UserWarning, match=r"extra\.csv: column\(s\) \['p0'\] are not outputs"):
        prob = rff.FitProblem("TissueModel", [d], ["alpha"])
    assert list(d.observed) == ["shear_stress", "perimeter"] and prob.n_points == 22
    d = rff.load_dataset(path, "Startup", settings={"rate": 0.1}, fixed={"p0": 3.7},
                         columns=["shear_stress", "p0"])
    with pytest.raises(ValueError, match=r"extra\.csv: column\(s\) \['p0'\] are not outputs"):
        rff.FitProblem("TissueModel", [d], ["alpha"])


def test_dataset_takes_none_for_no_errors_settings_or_fixed():
    x = np.linspace(0.5, 2.0, 4)
    d = rff.Dataset("Startup", "strain", x, {"shear_stress": x}, None, None, None)
    assert d.errors == {} and d.settings == {} and d.fixed == {} and not d.weighted
    d = rff.Dataset("Startup", "strain", x, {"shear_stress": x}, errors=None,
                    settings={"rate": 0.5}, fixed=None)
    assert d.grid().protocol.rate == 0.5


def test_unknown_protocol_lists_only_protocols():
    """The names offered are protocols (and, for data, the fittable ones), never the
    result classes or functions that rheoframe.protocols also exports."""
    from rheoframe.fit.grid import protocol_class

    x = np.array([1.0, 2.0])
    fittable = ("['AmplitudeSweep', 'Cessation', 'Creep', 'ExtensionalFlowCurve', "
                "'FlowCurve', 'FrequencySweep', 'PlanarExtension', 'Startup', 'StepStrain']")
    for name, start in (("Nope", "unknown protocol 'Nope'"),
                        ("OscillatoryResult", "unknown protocol 'OscillatoryResult'"),
                        ("Oscillatory", "protocol 'Oscillatory' cannot be fitted")):
        with pytest.raises(ValueError) as info:
            rff.Dataset(name, "time", x, {"shear_stress": x}, source="d.csv")
        assert str(info.value) == f"d.csv: {start}; fittable protocols: {fittable}"
        with pytest.raises(ValueError) as info:
            rff.from_frame(pd.DataFrame({"time": x}), name, source="f.csv")
        assert str(info.value) == f"f.csv: {start}; fittable protocols: {fittable}"
    with pytest.raises(ValueError) as info:
        protocol_class("registry")
    listed = str(info.value).split("protocols: ")[1]
    assert listed == str(sorted(rf.protocols.registry()))
    for name in ("OscillatoryResult", "SweepResult", "Protocol", "'get'", "'registry'"):
        assert name not in listed


def _maxwell_relaxation(t, G=2.0, lam=3.0):
    """UCM relaxation modulus after a step, exact: G(t) = G exp(-t / lam)."""
    return G * np.exp(-t / lam)


@pytest.mark.parametrize("times", [np.linspace(0.1, 8.0, 12),               # not from 0
                                   np.array([0.0, 0.3, 0.35, 1.0, 2.5, 7.0]),  # irregular
                                   np.geomspace(1e-3, 10.0, 9)])             # log, no t = 0
def test_step_strain_is_fitted_at_the_data_times(times):
    """Relaxation data on any time grid: the model runs at the data's own times (not only
    on the protocol's log grid), so a fit of exact UCM data recovers G and lam."""
    d = rff.Dataset("StepStrain", "time", times,
                    {"relaxation_modulus": _maxwell_relaxation(times)},
                    settings={"amplitude": 0.1})
    cols = d.grid().run(rf.models.Maxwell(modulus=2.0, relaxation_time=3.0))
    np.testing.assert_allclose(cols["time"], times, rtol=1e-12)
    np.testing.assert_allclose(cols["relaxation_modulus"], _maxwell_relaxation(times),
                               rtol=1e-7)
    res = rff.fit(rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"],
                                 initial={"modulus": 1.0, "relaxation_time": 1.0}))
    np.testing.assert_allclose(res.values, [2.0, 3.0], rtol=1e-6)


def test_cessation_runs_at_the_data_times():
    """Relaxation after steady shear of a UCM fluid, Sigma = G lam gd exp(-t / lam), at
    irregular times from after the stop."""
    t = np.array([0.01, 0.4, 0.5, 2.0, 6.5])
    d = rff.Dataset("Cessation", "time", t, {"shear_stress": t},
                    settings={"rate": 0.2, "strain_before": None})
    cols = d.grid().run(rf.models.Maxwell(modulus=2.0, relaxation_time=3.0))
    np.testing.assert_allclose(cols["time"], t, rtol=1e-12)
    np.testing.assert_allclose(cols["shear_stress"], 2.0 * 3.0 * 0.2 * np.exp(-t / 3.0),
                               rtol=1e-7)


def test_relaxation_times_come_from_the_data():
    x = np.linspace(0.0, 5.0, 6)
    for key, value in (("duration", 5.0), ("n", 6), ("spacing", "linear"), ("decades", 3.0)):
        with pytest.raises(ValueError, match=f"settings.{key} comes from the data's 'time'"):
            rff.Dataset("StepStrain", "time", x, {"shear_stress": x},
                        settings={"amplitude": 0.1, key: value}).grid()
    with pytest.raises(ValueError, match="must be >= 0; the first is -1"):
        rff.Dataset("Creep", "time", x - 1.0, {"strain": x},
                    settings={"stress": 0.5}).grid()


def test_creep_files_fit_strain_rate_and_compliance(tmp_path):
    """In creep data the strain (and rate) are what is measured: a file with time and
    strain has one observed column, not none; the compliance is an observable too."""
    t = np.geomspace(0.01, 10.0, 8)
    path = _write(tmp_path, pd.DataFrame({"time": t, "strain": 0.25 + 0.1 * t}), "creep.csv")
    d = rff.load_dataset(path, "Creep", settings={"stress": 0.5})
    assert d.x_name == "time" and list(d.observed) == ["strain"]
    frame = pd.DataFrame({"time": t, "strain": 0.5 * t, "rate": 0.5 + 0 * t,
                          "compliance": t, "compliance_error": 0.01 + 0 * t})
    d = rff.from_frame(frame.drop(columns="compliance_error"), "Creep",
                       settings={"stress": 0.5})
    assert list(d.observed) == ["strain", "rate", "compliance"]
    startup = rff.from_frame(frame.rename(columns={"time": "strain", "strain": "time"}),
                             "Startup", settings={"rate": 0.5})
    assert list(startup.observed) == ["compliance"]       # strain, time and rate are axes


def test_relative_error_option():
    """relative_error gives every fitted column errors level * |value|; values of 0, error
    columns as well, or a level outside (0, 1) are refused with the column named."""
    rates = np.geomspace(0.01, 1.0, 5)
    frame = pd.DataFrame({"rate": rates, "shear_stress": 6.0 * rates})
    d = rff.from_frame(frame, "FlowCurve", relative_error=0.03, source="flow.csv")
    np.testing.assert_allclose(d.errors["shear_stress"], 0.18 * rates, rtol=1e-14)
    assert d.weighted
    with pytest.raises(ValueError, match=r"flow\.csv: relative_error cannot weight column "
                                         r"'shear_stress': it is 0 at row 2"):
        rff.from_frame(frame.assign(shear_stress=[1.0, 2.0, 0.0, 3.0, 4.0]), "FlowCurve",
                       relative_error=0.03, source="flow.csv")
    with pytest.raises(ValueError, match="give '<name>_error' columns or relative_error"):
        rff.from_frame(frame.assign(shear_stress_error=0.1), "FlowCurve", relative_error=0.03)
    for bad in (0.0, 1.0, -0.1, True, "2%"):
        with pytest.raises(ValueError, match="must be a number with 0 < relative_error < 1"):
            rff.from_frame(frame, "FlowCurve", relative_error=bad)
