"""rheoframe.fit: parameter recovery with honest errors, degeneracies, Jacobian accuracy."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import rheoframe as rf
import rheoframe.fit as rff

MAXWELL = {"modulus": 2.0, "relaxation_time": 3.0}


def _maxwell_startup_stress(t, rate, G, lam):
    """UCM startup, exact: Sigma_xy = G gd lam (1 - exp(-t / lam))."""
    return G * rate * lam * (1 - np.exp(-t / lam))


def _maxwell_dataset(seed, noise=0.02, weighted=True, strain=3.0, n=31, rate=0.5):
    rng = np.random.default_rng(seed)
    strains = np.linspace(0.0, strain, n)
    clean = _maxwell_startup_stress(strains / rate, rate, MAXWELL["modulus"],
                                    MAXWELL["relaxation_time"])
    err = noise * np.ones(n)
    obs = clean + err * rng.normal(size=n)
    return rff.Dataset("Startup", "strain", strains, {"shear_stress": obs},
                       {"shear_stress": err} if weighted else {}, {"rate": rate},
                       source=f"maxwell seed {seed}")


def _tissue_flow_datasets(seed, true, p0s=(3.6, 3.8, 4.0), rel=0.02):
    rng = np.random.default_rng(seed)
    rates = np.geomspace(1e-3, 1.0, 12)
    out = []
    for p0 in p0s:
        r = rf.protocols.FlowCurve(rates).run(rf.models.TissueModel(p0=p0, **true))
        y = rff.result_columns(r)["shear_stress"]
        err = rel * np.abs(y)
        out.append(rff.Dataset("FlowCurve", "rate", rates,
                               {"shear_stress": y + err * rng.normal(size=y.size)},
                               {"shear_stress": err}, fixed={"p0": p0},
                               source=f"flow p0={p0}"))
    return out


def _coverage(z: np.ndarray) -> tuple[float, float, float]:
    a = np.abs(z)
    return float(np.mean(a < 1)), float(np.mean(a < 2)), float(np.mean(z**2))


def test_maxwell_recovery_coverage_weighted_and_unweighted():
    """Over 50 seeds x 2 parameters the true values fall within 1 and 2 reported standard
    errors at about the Gaussian rates (68 %, 95 %) and the mean squared pull is about 1:
    the errors are neither too small nor too large (errors 2x too large would put ~95 %
    within one error)."""
    for weighted in (True, False):
        pulls = []
        for seed in range(50):
            prob = rff.FitProblem("Maxwell", [_maxwell_dataset(seed, weighted=weighted)],
                                  ["modulus", "relaxation_time"],
                                  initial={"modulus": 1.0, "relaxation_time": 1.0})
            res = rff.fit(prob)
            assert res.success
            pulls.append((res.values - [2.0, 3.0]) / res.errors)
        one, two, z2 = _coverage(np.array(pulls))
        assert 0.55 < one < 0.85, (weighted, one)
        assert 0.88 < two <= 1.0, (weighted, two)
        assert 0.6 < z2 < 1.4, (weighted, z2)


def test_tissue_flow_curve_coverage():
    """The tissue model's four shape parameters from flow curves at three p0 (closed-form
    steady states): coverage over 25 seeds x 4 parameters."""
    true = {"p0_star": 3.85, "alpha": 0.36, "beta": 2.0, "tau_p": 0.1}
    pulls = []
    for seed in range(25):
        prob = rff.FitProblem("TissueModel", _tissue_flow_datasets(seed, true), list(true),
                              initial={"p0_star": 3.8, "alpha": 0.3, "beta": 1.8,
                                       "tau_p": 0.2})
        res = rff.fit(prob)
        pulls.append([(res[k][0] - v) / res[k][1] for k, v in true.items()])
    one, two, z2 = _coverage(np.array(pulls))
    assert 0.5 < one < 0.85 and 0.87 < two <= 1.0 and 0.6 < z2 < 1.5, (one, two, z2)


def test_tissue_joint_startup_and_flow_recovery():
    """A joint fit of startup (stress and perimeter) and flow curves at three p0 recovers
    p0*, alpha, beta, tau_p within 3 standard errors, each error < 10 %, chi2/dof ~ 1."""
    rng = np.random.default_rng(3)
    true = {"p0_star": 3.86, "alpha": 0.33, "beta": 2.2, "tau_p": 0.12}
    data = _tissue_flow_datasets(5, true)
    for p0 in (3.6, 3.8, 4.0):
        r = rf.protocols.Startup(rate=1e-3, strain=8.0, n=81).run(
            rf.models.TissueModel(p0=p0, **true))
        c = rff.result_columns(r)
        err = {"shear_stress": np.full(81, 0.01), "perimeter": np.full(81, 0.003)}
        obs = {k: c[k] + e * rng.normal(size=81) for k, e in err.items()}
        data.append(rff.Dataset("Startup", "strain", c["strain"], obs, err, {"rate": 1e-3},
                                {"p0": p0}, source=f"startup {p0}"))
    res = rff.fit(rff.FitProblem("TissueModel", data, list(true)))
    for k, v in true.items():
        value, error = res[k]
        assert abs(value - v) < 3 * error, (k, value, v, error)
        assert error < 0.1 * v
    assert 0.8 < res.reduced_chi2 < 1.2
    assert res.dof == res.n_points - 4 == 3 * 12 + 3 * 2 * 81 - 4


def test_errors_match_analytic_jacobian():
    """Standard errors and correlation from the finite-difference Jacobian agree with those
    of the exact UCM derivatives (central differences through the compiled kernel)."""
    d = _maxwell_dataset(0, noise=0.002, strain=0.5, n=21, rate=0.5)  # t <= lam / 3
    res = rff.fit(rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"]))
    G, lam = res.values
    t = d.x / 0.5
    e = np.exp(-t / lam)
    J = np.column_stack([0.5 * lam * (1 - e), G * 0.5 * ((1 - e) - (t / lam) * e)]) / 0.002
    cov = np.linalg.inv(J.T @ J)
    err = np.sqrt(np.diag(cov))
    np.testing.assert_allclose(res.errors, err, rtol=1e-4)
    corr = cov[0, 1] / (err[0] * err[1])
    assert abs(res.correlation[0, 1] - corr) < 1e-5
    assert abs(corr) > 0.95
    assert [c[:2] for c in res.correlated] == [("modulus", "relaxation_time")]
    assert "strongly correlated: modulus, relaxation_time" in res.report()


def test_exact_degeneracy_is_flagged():
    """A Maxwell flow curve only fixes G lam (Sigma = G lam gd): the fit reports one
    degenerate direction along (G, -lam) (d(G lam) = 0), infinite errors (null in JSON), yet the
    product is recovered."""
    rates = np.geomspace(0.01, 1.0, 8)
    y = MAXWELL["modulus"] * MAXWELL["relaxation_time"] * rates
    d = rff.Dataset("FlowCurve", "rate", rates, {"shear_stress": y * (1 + 0.01 *
                    np.random.default_rng(0).normal(size=8))}, {"shear_stress": 0.01 * y})
    res = rff.fit(rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"]))
    assert len(res.degenerate) == 1
    direction = np.array(list(res.degenerate[0]["direction"].values()))
    expected = np.array([res.values[0], -res.values[1]])
    expected /= np.linalg.norm(expected)
    assert abs(abs(direction @ expected) - 1) < 1e-6
    assert np.all(np.isinf(res.errors))
    out = res.to_dict()
    assert out["parameters"]["modulus"]["error"] is None
    assert abs(np.prod(res.values) - 6.0) < 0.05
    assert "degenerate direction" in res.report()


def test_unconstrained_scale_is_degenerate_and_others_unaffected():
    """Varying orientation_scale without orientation data: a zero Jacobian column, flagged,
    while G and lam keep finite errors."""
    res = rff.fit(rff.FitProblem("Maxwell", [_maxwell_dataset(1)],
                                 ["modulus", "relaxation_time", "orientation_scale"]))
    assert len(res.degenerate) == 1
    assert abs(res.degenerate[0]["direction"]["orientation_scale"]) > 0.999
    assert np.isinf(res["orientation_scale"][1])
    assert np.all(np.isfinite(res.errors[:2]))


def test_orientation_scale_is_recovered():
    """Data orientation = k * model orientation (the vertex convention question): the fit
    recovers k and the model parameters together."""
    m = rf.models.TissueModel(p0=3.7)
    c = rff.result_columns(rf.protocols.Startup(rate=1e-3, strain=6.0, n=61).run(m))
    rng = np.random.default_rng(2)
    err = {"shear_stress": np.full(61, 0.005), "orientation_xy": np.full(61, 0.002)}
    obs = {"shear_stress": c["shear_stress"] + err["shear_stress"] * rng.normal(size=61),
           "orientation_xy": 0.2 * c["orientation_xy"]
           + err["orientation_xy"] * rng.normal(size=61)}
    d = rff.Dataset("Startup", "strain", c["strain"], obs, err, {"rate": 1e-3}, {"p0": 3.7})
    res = rff.fit(rff.FitProblem("TissueModel", [d], ["beta", "orientation_scale"],
                                 initial={"beta": 1.5}))
    assert abs(res["orientation_scale"][0] - 0.2) < 3 * res["orientation_scale"][1]
    assert abs(res["beta"][0] - 2.0) < 3 * res["beta"][1]


def test_per_dataset_parameters_and_nonuniform_time_grid():
    """Startups tabulated against log-spaced time (not on a protocol grid) are computed on
    the data's own times; p0 fixed per data set."""
    true = {"alpha": 0.4}
    data = []
    rng = np.random.default_rng(4)
    for p0 in (3.7, 3.95):
        m = rf.models.TissueModel(p0=p0, **true)
        t = np.geomspace(10.0, 8000.0, 40)
        r = m.respond(rf.Flow.simple_shear(1e-3), t)
        y = r.stress[:, 0, 1]
        data.append(rff.Dataset("Startup", "time", t, {"shear_stress": y + 0.005 *
                                rng.normal(size=40)}, {"shear_stress": np.full(40, 0.005)},
                                {"rate": 1e-3}, {"p0": p0}))
    res = rff.fit(rff.FitProblem("TissueModel", data, ["alpha"]))
    assert abs(res["alpha"][0] - 0.4) < 3 * res["alpha"][1]
    assert [f["values"]["p0"] for f in res.fixed] == [3.7, 3.95]


def test_multistart_finds_the_global_minimum_reproducibly():
    """From a poor start, multi-start reaches the true minimum; the same seed gives the same
    starts."""
    prob = rff.FitProblem("Maxwell", [_maxwell_dataset(2)], ["modulus", "relaxation_time"],
                          initial={"modulus": 1e-3, "relaxation_time": 50.0},
                          bounds={"modulus": (1e-3, 100.0), "relaxation_time": (0.1, 50.0)})
    a = rff.fit(prob, starts=6, seed=1)
    b = rff.fit(prob, starts=6, seed=1)
    assert a.starts == b.starts and len(a.starts) == 6
    assert min(a.starts) == pytest.approx(a.chi2)
    assert abs(a.values[0] - 2.0) < 3 * a.errors[0]


def test_jacobian_methods_agree():
    prob = rff.FitProblem("TissueModel", _tissue_flow_datasets(0, {"alpha": 0.36}),
                          ["alpha", "beta", "tau_p"])
    central = prob.jacobian(prob.theta0)
    prob.jacobian_method = "forward"
    forward = prob.jacobian(prob.theta0)
    np.testing.assert_allclose(forward, central, rtol=2e-3, atol=1e-6 * np.abs(central).max())


def test_problem_validation_messages():
    d = _maxwell_dataset(0)
    with pytest.raises(ValueError, match="no parameter 'G'"):
        rff.FitProblem("Maxwell", [d], ["G"])
    with pytest.raises(ValueError, match="unknown model"):
        rff.FitProblem("Nope", [d], ["modulus"])
    with pytest.raises(ValueError, match="both varied and fixed"):
        rff.FitProblem("Maxwell", [d], ["modulus"], fixed={"modulus": 1.0})
    with pytest.raises(ValueError, match=r"bounds\['modulus'\]"):
        rff.FitProblem("Maxwell", [d], ["modulus"], bounds={"modulus": (-1.0, 2.0)})
    with pytest.raises(ValueError, match="outside its bounds"):
        rff.FitProblem("Maxwell", [d], ["modulus"], initial={"modulus": 5.0},
                       bounds={"modulus": (0.1, 2.0)})
    with pytest.raises(ValueError, match="'p0'.*vary it or fix it"):
        rff.FitProblem("TissueModel", [d], ["alpha"])
    with pytest.raises(ValueError, match="not outputs of Maxwell"):
        bad = rff.Dataset("Startup", "strain", d.x, {"perimeter": d.x}, settings={"rate": 1})
        rff.FitProblem("Maxwell", [bad], ["modulus"])
    unweighted = _maxwell_dataset(1, weighted=False)
    with pytest.raises(ValueError, match="for every observed column"):
        rff.FitProblem("Maxwell", [d, unweighted], ["modulus"])
    with pytest.raises(ValueError, match="needs settings.rate"):
        rff.Dataset("Startup", "strain", d.x, d.observed).grid()


def _fluidity_two_points():
    """A startup of FluidityMaxwell at two strains (2 values) for its 3 parameters."""
    x = np.array([0.5, 1.0])
    c = rff.result_columns(rf.protocols.Startup(rate=0.5, strain=1.0, n=3).run(
        rf.models.FluidityMaxwell()))
    return rff.Dataset("Startup", "strain", x, {"shear_stress": c["shear_stress"][1:]},
                       {"shear_stress": np.full(2, 0.01)}, {"rate": 0.5}, source="two points")


def test_fewer_points_than_parameters_is_unidentifiable():
    """dof < 0 (2 values, 3 parameters): every parameter degenerate with an infinite error,
    every correlation undefined, the null direction the Jacobian cannot see flagged, and the
    report and a warning say the data cannot determine the parameters."""
    problem = rff.FitProblem("FluidityMaxwell", [_fluidity_two_points()],
                             ["modulus", "tau0", "beta"], initial={"modulus": 1.3})
    with pytest.warns(UserWarning, match=r"2 fitted value\(s\) for 3 varied parameters "
                                         r"\(dof = -1\)"):
        res = rff.fit(problem)
    assert res.dof == -1 and res.singular_values.shape == (3,)
    assert np.all(np.isinf(res.errors))
    assert len(res.degenerate) >= 1 and res.degenerate[-1]["singular_value_ratio"] == 0.0
    out = res.to_dict()
    assert all(p["error"] is None for p in out["parameters"].values())
    assert out["correlation"]["modulus"]["tau0"] is None
    report = res.report()
    assert "cannot determine the parameters" in report
    assert "C(modulus, tau0) = undefined (fewer points than parameters)" in report
    assert "+/- inf" in report and not re.search(r"\+/- \d", report)


def test_unweighted_fit_with_no_degrees_of_freedom_has_unknown_errors():
    """Without errors the scatter sets the errors; with dof = 0 there is none to measure:
    the errors are unknown (nan, null in JSON), not the unit-weight numbers."""
    x = np.array([1.0, 3.0])
    y = _maxwell_startup_stress(x / 0.5, 0.5, 2.0, 3.0) * np.array([1.01, 0.99])
    d = rff.Dataset("Startup", "strain", x, {"shear_stress": y}, {}, {"rate": 0.5})
    with pytest.warns(UserWarning, match="dof = 0: the scatter cannot be estimated"):
        res = rff.fit(rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"]))
    assert res.dof == 0 and np.all(np.isnan(res.errors))
    assert res.to_dict()["parameters"]["modulus"]["error"] is None
    assert "C(modulus, relaxation_time) = undefined (unknown errors)" in res.report()


def test_correlation_is_undefined_beside_a_degenerate_direction():
    """A parameter in a degenerate direction has an infinite error, so its correlations
    are undefined (null), not 0; the pair of well-determined parameters keeps its own."""
    rates = np.geomspace(0.01, 1.0, 8)
    y = 6.0 * rates
    flow = rff.Dataset("FlowCurve", "rate", rates, {"shear_stress": y}, {"shear_stress": 0.01 * y})
    res = rff.fit(rff.FitProblem("Maxwell", [flow], ["modulus", "relaxation_time"]))
    assert np.isnan(res.correlation[0, 1]) and res.correlation[0, 0] == 1.0
    assert res.to_dict()["correlation"]["modulus"]["relaxation_time"] is None
    report = res.report()
    assert ("C(modulus, relaxation_time) = undefined (modulus and relaxation_time in a "
            "degenerate direction)") in report
    assert "+0.0000" not in report
    partly = rff.fit(rff.FitProblem("Maxwell", [_maxwell_dataset(1)],
                                    ["modulus", "relaxation_time", "orientation_scale"]))
    c = partly.correlation
    assert np.isfinite(c[0, 1]) and np.isnan(c[0, 2]) and np.isnan(c[1, 2])
    assert "C(modulus, orientation_scale) = undefined (orientation_scale in a" in partly.report()


def test_bounds_and_initial_of_a_parameter_not_varied_are_refused():
    d = _maxwell_dataset(0)
    with pytest.raises(ValueError, match=r"bounds\['relaxation_time'\] is given but "
                                         r"'relaxation_time' is not varied"):
        rff.FitProblem("Maxwell", [d], ["modulus"], bounds={"relaxation_time": (1.0, 5.0)})
    with pytest.raises(ValueError, match=r"initial\['relaxation_time'\] is given but .*"
                                         r"give the value in fixed"):
        rff.FitProblem("Maxwell", [d], ["modulus"], initial={"relaxation_time": 2.0})
    rff.FitProblem("Maxwell", [d], ["modulus"], bounds={"modulus": (1.0, 5.0)},
                   initial={"modulus": 2.0})      # varied: accepted


def _maxwell_flow_curve(seed, relative):
    """A Maxwell flow curve over 3 decades (Sigma = G lam gd), 2 % relative noise or noise
    of one size (2 % of the middle value), without errors."""
    rng = np.random.default_rng(seed)
    rates = np.geomspace(0.01, 10.0, 16)
    y = 6.0 * rates
    noise = 0.02 * (y if relative else np.median(y))
    return rff.Dataset("FlowCurve", "rate", rates,
                       {"shear_stress": y + noise * rng.normal(size=y.size)},
                       source=f"flow seed {seed}")


def _growth_warnings(res_or_call):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = res_or_call()
    return res, [str(w.message) for w in caught if "grow with the signal" in str(w.message)]


def test_relative_noise_without_errors_is_warned_about():
    """Unit weights on data with relative noise over decades: the fit warns that the
    residuals grow with the signal and points to relative errors; with noise of one size
    it does not; with relative errors given (relative_error) it does not either."""
    fixed = {"relaxation_time": 3.0}
    for seed in range(3):
        res, found = _growth_warnings(lambda seed=seed: rff.fit(rff.FitProblem(
            "Maxwell", [_maxwell_flow_curve(seed, True)], ["modulus"], fixed=fixed)))
        assert len(found) == 1 and "shear_stress_error" in found[0]
        assert "relative_error" in found[0] and found[0] in res.warnings
        assert "grow with the signal" in res.report()
        _, found = _growth_warnings(lambda seed=seed: rff.fit(rff.FitProblem(
            "Maxwell", [_maxwell_flow_curve(seed, False)], ["modulus"], fixed=fixed)))
        assert found == []
    d = _maxwell_flow_curve(0, True)
    weighted = rff.Dataset(d.protocol, d.x_name, d.x, d.observed,
                           rff.relative_errors(d.observed, 0.02))
    res, found = _growth_warnings(lambda: rff.fit(rff.FitProblem(
        "Maxwell", [weighted], ["modulus"], fixed=fixed)))
    assert found == [] and res.weighted


def test_residual_growth_slope():
    """The slope of log|r| on log|fit| and its standard error, as a straight-line least
    squares (numpy.polyfit) gives them: 1 for residuals proportional to the signal, 0 for
    residuals of one size; None over less than a decade or at integration-error level."""
    from rheoframe.fit.solve import residual_growth

    y = np.geomspace(1.0, 1e3, 20)
    assert residual_growth(y, 0.01 * y)[0] == pytest.approx(1.0, abs=1e-12)
    assert residual_growth(y, np.full(20, 0.5))[0] == pytest.approx(0.0, abs=1e-12)
    r = 0.01 * y**0.7 * np.random.default_rng(0).normal(size=20)
    (slope, _), cov = np.polyfit(np.log(y), np.log(np.abs(r)), 1, cov="unscaled")
    rest = np.log(np.abs(r)) - np.polyval([slope, _], np.log(y))
    se = np.sqrt(cov[0, 0] * (rest @ rest) / 18)
    np.testing.assert_allclose(residual_growth(y, r), (slope, se), rtol=1e-10)
    assert residual_growth(np.linspace(1.0, 5.0, 20), r) is None        # under a decade
    assert residual_growth(y, 1e-9 * y) is None                         # exact data


def test_leverages_studentize_the_residuals():
    """Leverages are the hat matrix's diagonal (summing to the rank); residual_growth
    divides each residual by sqrt(1 - h) and leaves out points with h = 1."""
    from rheoframe.fit.solve import leverages, residual_growth

    rng = np.random.default_rng(1)
    J = rng.normal(size=(20, 3))
    h = leverages(J)
    np.testing.assert_allclose(h, np.diag(J @ np.linalg.pinv(J)), atol=1e-12)
    assert h.sum() == pytest.approx(3.0)
    assert leverages(np.column_stack([J, J[:, 0]])).sum() == pytest.approx(3.0)  # degenerate
    y = np.geomspace(1.0, 1e3, 20)
    r = 0.01 * y * rng.normal(size=20)
    h = np.linspace(0.0, 0.9, 20)
    np.testing.assert_allclose(residual_growth(y, r, h), residual_growth(y, r / np.sqrt(1 - h)))
    h[-1] = 1.0
    np.testing.assert_allclose(residual_growth(y, r, h),
                               residual_growth(y[:-1], r[:-1] / np.sqrt(1 - h[:-1])))
