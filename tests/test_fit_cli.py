"""``rheoframe fit SPEC.toml --out DIR``: the round trip from files to parameters.json."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

import rheoframe as rf
from rheoframe.apps.cli import main
from rheoframe.fit import result_columns

TRUE = {"p0_star": 3.83, "alpha": 0.4, "beta": 1.8, "tau_p": 0.15}


def _write_data(tmp_path, seed=7, p0s=(3.6, 3.8, 3.95)):
    """Noisy startup (stress, perimeter) and flow curves at several p0, and the spec."""
    rng = np.random.default_rng(seed)
    lines = ['model = "TissueModel"', 'vary = ["p0_star", "alpha", "beta", "tau_p"]',
             "", "[initial]", "p0_star = 3.8", "alpha = 0.3", "beta = 2.0", "tau_p = 0.1", ""]
    for p0 in p0s:
        m = rf.models.TissueModel(p0=p0, **TRUE)
        c = result_columns(rf.protocols.Startup(rate=1e-3, strain=8.0, n=81).run(m))
        e, pe = np.full(81, 0.01), np.full(81, 0.003)
        pd.DataFrame({"strain": c["strain"], "time": c["time"],
                      "shear_stress": c["shear_stress"] + e * rng.normal(size=81),
                      "shear_stress_error": e,
                      "perimeter": c["perimeter"] + pe * rng.normal(size=81),
                      "perimeter_error": pe}).to_csv(tmp_path / f"startup_{p0:.2f}.csv",
                                                     index=False)
        rates = np.geomspace(1e-3, 1.0, 12)
        c = result_columns(rf.protocols.FlowCurve(rates).run(m))
        e = 0.03 * np.abs(c["shear_stress"])
        pd.DataFrame({"rate": rates, "shear_stress": c["shear_stress"] + e * rng.normal(size=12),
                      "shear_stress_error": e}).to_csv(tmp_path / f"flow_{p0:.2f}.csv",
                                                       index=False)
        lines += ["[[data]]", 'protocol = "Startup"', "settings = { rate = 1e-3 }",
                  f"fixed = {{ p0 = {p0} }}", f'file = "startup_{p0:.2f}.csv"', "",
                  "[[data]]", 'protocol = "FlowCurve"', f"fixed = {{ p0 = {p0} }}",
                  f'file = "flow_{p0:.2f}.csv"', ""]
    spec = tmp_path / "spec.toml"
    spec.write_text("\n".join(lines))
    return spec


def test_cli_round_trip(tmp_path, capsys):
    spec = _write_data(tmp_path)
    out = tmp_path / "out"
    assert main(["fit", str(spec), "--out", str(out)]) == 0
    result = json.loads((out / "parameters.json").read_text())
    assert set(result) == {"parameters", "correlation", "reduced_chi2", "dof", "n_points"}
    assert list(result["parameters"]) == list(TRUE)
    for name, true in TRUE.items():
        p = result["parameters"][name]
        assert set(p) == {"value", "error"}
        assert abs(p["value"] - true) < 3 * p["error"], (name, p)
        assert p["error"] < 0.1 * true
        assert result["correlation"][name][name] == 1.0
        for other in TRUE:
            assert result["correlation"][name][other] == result["correlation"][other][name]
    assert result["n_points"] == 3 * (2 * 81 + 12) and result["dof"] == result["n_points"] - 4
    assert 0.7 < result["reduced_chi2"] < 1.3
    for p0 in ("3.60", "3.80", "3.95"):
        for kind in ("startup", "flow"):
            assert (out / f"{kind}_{p0}.png").stat().st_size > 10_000
            curve = pd.read_csv(out / f"{kind}_{p0}_fit.csv")
            res = pd.read_csv(out / f"{kind}_{p0}_residuals.csv")
            assert "shear_stress" in curve and "shear_stress_residual" in res
    # the residual file is consistent with the fitted curve and the data
    res = pd.read_csv(out / "startup_3.60_residuals.csv")
    np.testing.assert_allclose(
        res.shear_stress_residual,
        (res.shear_stress_fit - res.shear_stress) / res.shear_stress_error, rtol=1e-6,
        atol=1e-8)
    report = (out / "report.txt").read_text()
    assert "reduced chi2" in report and "alpha" in report
    details = json.loads((out / "fit_details.json").read_text())
    assert details["errors_from"] == "data" and len(details["datasets"]) == 6
    assert "wrote" in capsys.readouterr().out


def test_cli_spec_errors(tmp_path, capsys):
    """Bad specs end in one line naming the file and the problem, exit status 2."""
    spec = tmp_path / "spec.toml"
    cases = [
        ('model = "TissueModel"\nvary = ["alpha"]\nfoo = 1\n[[data]]\n'
         'protocol = "FlowCurve"\nfile = "x.csv"\n', r"spec\.toml: unknown key\(s\) \['foo'\]"),
        ('model = "TissueModel"\nvary = ["alpha"]\n[[data]]\n'
         'protocol = "FlowCurve"\nfixed = { p0 = 3.7 }\nfile = "x.csv"\n', r"x\.csv"),
        ('model = "TissueModel"\nvary = ["alpha"]\n[[data]]\nfile = "x.csv"\n',
         r"data\[0\] needs 'protocol'"),
    ]
    for text, message in cases:
        spec.write_text(text)
        assert main(["fit", str(spec), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert re.search(message, err), err
        assert err.count("\n") == 1 and "rheoframe fit: error:" in err


def test_posterior_agrees_with_linearised_errors(tmp_path):
    """emcee around a well-determined Maxwell fit: posterior widths match the covariance
    errors (the model is nearly linear there), and the CLI writes the corner plot."""
    from rheoframe.fit import Dataset, FitProblem, fit
    from rheoframe.fit.bayes import corner_plot, sample_posterior

    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 3.0, 31)
    y = 2.0 * 0.5 * 3.0 * (1 - np.exp(-x / 0.5 / 3.0))
    d = Dataset("Startup", "strain", x, {"shear_stress": y + 0.02 * rng.normal(size=31)},
                {"shear_stress": np.full(31, 0.02)}, {"rate": 0.5})
    problem = FitProblem("Maxwell", [d], ["modulus", "relaxation_time"])
    result = fit(problem)
    post = sample_posterior(problem, result, walkers=8, steps=250, seed=1)
    std = post.samples.std(axis=0)
    np.testing.assert_allclose(std, result.errors, rtol=0.25)
    assert np.all(np.abs(post.samples.mean(axis=0) - result.values) < 0.3 * result.errors)
    a, b = (sample_posterior(problem, result, walkers=8, steps=10, seed=3) for _ in range(2))
    np.testing.assert_array_equal(a.samples, b.samples)      # seeded
    assert corner_plot(post, tmp_path / "corner.png").stat().st_size > 10_000


def _maxwell_spec(tmp_path, rows=31, vary=("modulus", "relaxation_time"), extra="",
                  data_extra="", errors=True, seed=0):
    """A Maxwell startup CSV (2 % noise on G lam gd (1 - exp(-t / lam))) and its spec."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.1, 3.0, rows)
    y = 2.0 * 0.5 * 3.0 * (1 - np.exp(-x / 0.5 / 3.0))
    frame = pd.DataFrame({"strain": x, "shear_stress": y + 0.02 * rng.normal(size=rows)})
    if errors:
        frame["shear_stress_error"] = 0.02
    frame.to_csv(tmp_path / "startup.csv", index=False)
    spec = tmp_path / "spec.toml"
    spec.write_text(f'model = "Maxwell"\nvary = {list(vary)!r}\n{extra}\n[[data]]\n'
                    f'protocol = "Startup"\nsettings = {{ rate = 0.5 }}\nfile = "startup.csv"\n'
                    f"{data_extra}\n".replace("'", '"'))
    return spec


def test_cli_refuses_fewer_points_than_parameters(tmp_path, capsys):
    """2 data values, 3 varied parameters: refused before fitting, exit status 2, the
    message naming the counts; nothing written."""
    spec = _maxwell_spec(tmp_path, rows=2, vary=("modulus", "relaxation_time",
                                                 "orientation_scale"))
    out = tmp_path / "out"
    assert main(["fit", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"2 data value\(s\) for 3 varied parameters .*cannot determine them",
                     err), err
    assert not out.exists()


def test_cli_unconverged_fit_exits_nonzero_and_flags_its_outputs(tmp_path, capsys):
    """A fit stopped at max_nfev: exit status 2 with the solver's reason, and report.txt
    and parameters.json say so (success: false, message), the specified keys unchanged."""
    spec = _maxwell_spec(tmp_path, extra="[options]\nmax_nfev = 1\n")
    out = tmp_path / "out"
    assert main(["fit", str(spec), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "rheoframe fit: error: the fit did not converge: The maximum number of function " \
           "evaluations is exceeded." in err
    result = json.loads((out / "parameters.json").read_text())
    assert set(result) == {"parameters", "correlation", "reduced_chi2", "dof", "n_points",
                           "success", "message"}
    assert result["success"] is False and "maximum number" in result["message"]
    report = (out / "report.txt").read_text()
    assert "success       = False" in report and "the fit did not converge" in report
    ok = _maxwell_spec(tmp_path)
    assert main(["fit", str(ok), "--out", str(tmp_path / "ok"), "--no-figures"]) == 0
    assert "success" not in json.loads((tmp_path / "ok" / "parameters.json").read_text())


def test_cli_posterior_steps_follow_one_rule(tmp_path, capsys):
    """--posterior STEPS takes what sample_posterior takes (an integer >= 10): 0, -5 and 9
    are refused alike, before any fitting; no flag, no posterior."""
    spec = _maxwell_spec(tmp_path)
    for steps in ("0", "-5", "9", "ten"):
        with pytest.raises(SystemExit) as stop:
            main(["fit", str(spec), "--out", str(tmp_path / "o"), "--posterior", steps])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert f"STEPS must be an integer >= 10, got {steps!r}" in err, err
        assert not (tmp_path / "o").exists()
    assert main(["fit", str(spec), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    assert not (tmp_path / "o" / "posterior.npz").exists()
    from rheoframe.fit.bayes import MIN_STEPS, sample_posterior

    assert MIN_STEPS == 10
    with pytest.raises(ValueError, match="steps = 9 must be an integer >= 10"):
        sample_posterior(None, None, steps=9)


def test_cli_fits_a_creep_file(tmp_path):
    """A creep CSV of time and strain (the issue's file) fits like any other protocol."""
    creep = rf.protocols.Creep(stress=0.5, duration=10.0, n=12, decades=3.0)
    c = result_columns(creep.run(rf.models.Maxwell(modulus=2.0, relaxation_time=3.0)))
    rng = np.random.default_rng(1)
    pd.DataFrame({"time": c["time"], "strain": c["strain"] + 0.002 * rng.normal(size=12),
                  "strain_error": 0.002}).to_csv(tmp_path / "creep.csv", index=False)
    spec = tmp_path / "spec.toml"
    spec.write_text('model = "Maxwell"\nvary = ["modulus", "relaxation_time"]\n'
                    "[initial]\nmodulus = 1.0\n[[data]]\nprotocol = \"Creep\"\n"
                    'settings = { stress = 0.5 }\nfile = "creep.csv"\n')
    assert main(["fit", str(spec), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    result = json.loads((tmp_path / "out" / "parameters.json").read_text())
    for name, true in (("modulus", 2.0), ("relaxation_time", 3.0)):
        p = result["parameters"][name]
        assert abs(p["value"] - true) < 3 * p["error"] and p["error"] < 0.05 * true


def test_cli_relative_error_and_scale_covariance(tmp_path):
    """[[data]] relative_error weights a file without error columns; [options]
    scale_covariance scales the errors by the reduced chi2; bad values are refused."""
    spec = _maxwell_spec(tmp_path, errors=False, data_extra="relative_error = 0.02",
                         extra="[options]\nscale_covariance = true\n")
    assert main(["fit", str(spec), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    residuals = pd.read_csv(tmp_path / "out" / "startup_residuals.csv")
    np.testing.assert_allclose(residuals.shear_stress_error, 0.02 * residuals.shear_stress,
                               rtol=1e-9)
    details = json.loads((tmp_path / "out" / "fit_details.json").read_text())
    assert details["errors_from"] == "data, scaled by reduced chi2"
    bad = _maxwell_spec(tmp_path, errors=False, extra="[options]\nscale_covariance = 1\n")
    assert main(["fit", str(bad), "--out", str(tmp_path / "o2")]) == 2


@pytest.mark.parametrize("name, content, problem", [
    ("empty.csv", b"", "is empty"),
    ("comments.csv", b"# only a comment\n", "has no columns"),
    ("header.csv", b"time,strain\n", "has a header (time, strain) but no data rows"),
    ("data.xls", b"time,strain\n0,1\n1,2\n", "is named .xls but holds text"),
    ("data.xlsx", b"\x00\x01garbage", "is not a readable Excel workbook"),
])
def test_unreadable_data_files_are_one_line_naming_the_path(tmp_path, capsys, name, content,
                                                            problem):
    """Issue 16 item 15: an empty CSV or a CSV named .xls gave a pandas traceback."""
    (tmp_path / name).write_bytes(content)
    spec = tmp_path / "spec.toml"
    spec.write_text('model = "Maxwell"\nvary = ["modulus"]\n[[data]]\nprotocol = "Creep"\n'
                    f'settings = {{ stress = 0.5 }}\nfile = "{name}"\n')
    assert main(["fit", str(spec), "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and problem in err[0], err
