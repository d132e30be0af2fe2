"""Forward sensitivities (rheoframe.solving.sensitivity, rheoframe.fit.sensitivities) against
independent derivatives: the exact UCM startup, Richardson-extrapolated central differences
of tightly integrated tissue startups and flow curves, and fits with both Jacobians.
"""

from __future__ import annotations

import numpy as np
import pytest

import rheoframe as rf
import rheoframe.fit as rff
from rheoframe.fit.sensitivities import Replay, dataset_jacobian
from rheoframe.solvers import Rosenbrock

TIGHT = Rosenbrock(rtol=1e-12)
#: The parameters varied in the tissue tests (one compiled sensitivity system for all).
TISSUE_VARY = ["C", "p0_star", "tau_p", "orientation_scale"]


def _tissue_startup(p0=3.6, rate=1e-3, n=41, strain=6.0):
    m = rf.models.TissueModel(p0=p0)
    c = rff.result_columns(rf.protocols.Startup(rate=rate, strain=strain, n=n).run(m))
    observed = {k: c[k] for k in ("shear_stress", "perimeter", "orientation_xy")}
    errors = {"shear_stress": np.full(n, 0.01), "perimeter": np.full(n, 0.005),
              "orientation_xy": np.full(n, 0.01)}
    return rff.Dataset("Startup", "strain", c["strain"], observed, errors, {"rate": rate},
                       {"p0": p0}, f"startup {p0}")


def _tissue_flow_curve(p0=3.7):
    rates = np.geomspace(1e-3, 1.0, 8)
    m = rf.models.TissueModel(p0=p0)
    c = rff.result_columns(rf.protocols.FlowCurve(rates).run(m))
    observed = {k: c[k] for k in ("shear_stress", "perimeter", "orientation_xx")}
    errors = {k: 0.02 * np.abs(v) + 1e-3 for k, v in observed.items()}
    return rff.Dataset("FlowCurve", "rate", rates, observed, errors, {}, {"p0": p0},
                       f"flow {p0}")


def _richardson(problem: rff.FitProblem, theta: np.ndarray, rel: float = 1e-3):
    """Central differences of the residuals with steps ``h`` and ``h / 2``, Richardson
    extrapolated (error O(h^4)); returns ``(extrapolated, |D(h/2) - extrapolated|)``.
    """
    def central(h):
        cols = []
        for j, t in enumerate(theta):
            step = h * max(abs(t), 1e-3)
            up, down = theta.copy(), theta.copy()
            up[j] += step
            down[j] -= step
            cols.append((problem.residuals(up) - problem.residuals(down)) / (2 * step))
        return np.stack(cols, axis=1)

    coarse, fine = central(rel), central(rel / 2)
    extrapolated = (4 * fine - coarse) / 3
    return extrapolated, np.abs(fine - extrapolated)


def test_maxwell_startup_sensitivities_are_the_exact_derivatives():
    """UCM startup: Sigma_xy = G gd lam (1 - e^(-t/lam)); d/dG and d/dlam in closed form."""
    rate, G, lam = 0.5, 2.0, 3.0
    strains = np.linspace(0.0, 3.0, 31)
    t = strains / rate
    d = rff.Dataset("Startup", "strain", strains, {"shear_stress": np.zeros(31)},
                    {"shear_stress": np.full(31, 0.1)}, {"rate": rate})
    problem = rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"],
                             initial={"modulus": G, "relaxation_time": lam}, solver=TIGHT,
                             jacobian="sensitivity")
    J = problem.jacobian(problem.theta0)
    e = np.exp(-t / lam)
    exact = np.column_stack([rate * lam * (1 - e), G * rate * ((1 - e) - (t / lam) * e)])
    exact /= 0.1
    np.testing.assert_allclose(J, exact, rtol=0, atol=1e-9 * np.abs(exact).max())


def test_tissue_startup_sensitivities_match_richardson_differences():
    """Every column (stress, perimeter, scaled orientation) and parameter (the rest state
    depends on p0*, the stress directly on C) against Richardson-extrapolated central
    differences at rtol 1e-12 (relative steps 4e-3 and 2e-3), to 1e-6 of each column's
    largest value.  The reference's own error is up to ~4e-7 there (the tau_p column: the
    integration error of the perimeter, ~1e-12 of 3.6, differenced over a step of 4e-4)."""
    d = _tissue_startup()
    problem = rff.FitProblem("TissueModel", [d], TISSUE_VARY, solver=TIGHT,
                             jacobian="sensitivity",
                             initial={"orientation_scale": 1.3, "p0_star": 3.8})
    theta = problem.theta0
    J = problem.jacobian(theta)
    reference, spread = _richardson(problem, theta, 4e-3)
    scale = np.abs(reference).max(axis=0)
    assert np.all(spread.max(axis=0) < 1e-5 * scale)         # the step is asymptotic
    assert np.all(np.abs(J - reference).max(axis=0) < 1e-6 * scale)
    # at rest p = p0* (p0 < p0*): d perimeter / d p0* = 1, over the perimeter's error 0.005
    # (to the round-off of the output map's difference, eps / STEP ~ 2e-11)
    assert J[d.x.size, 1] == pytest.approx(1 / 0.005, rel=1e-10)


def test_tissue_flow_curve_sensitivities_match_richardson_differences():
    """Implicit-function sensitivities of steady states, -J^{-1} df/dtheta, against central
    differences of the closed-form steady states."""
    d = _tissue_flow_curve()
    problem = rff.FitProblem("TissueModel", [d], TISSUE_VARY, solver=TIGHT,
                             jacobian="sensitivity", initial={"orientation_scale": 0.8})
    theta = problem.theta0
    J = problem.jacobian(theta)
    reference, spread = _richardson(problem, theta)
    scale = np.abs(reference).max(axis=0)
    assert np.all(spread.max(axis=0) < 1e-6 * scale)
    assert np.all(np.abs(J - reference).max(axis=0) < 1e-8 * scale)


def test_a_fit_gives_the_same_parameters_with_both_jacobians():
    """A joint startup + flow-curve fit: sensitivities and central differences agree to
    1e-3 standard errors."""
    rng = np.random.default_rng(3)
    data = []
    for d in (_tissue_startup(p0=3.6), _tissue_flow_curve(p0=3.7)):
        noisy = {k: v + d.errors[k] * rng.normal(size=v.size) for k, v in d.observed.items()}
        data.append(rff.Dataset(d.protocol, d.x_name, d.x, noisy, d.errors, d.settings,
                                d.fixed, d.label))
    start = {"C": 0.9, "p0_star": 3.8, "tau_p": 0.12, "orientation_scale": 1.1}
    fits = [rff.fit(rff.FitProblem("TissueModel", data, TISSUE_VARY, initial=start,
                                   jacobian=method)) for method in ("central", "sensitivity")]
    assert all(f.success for f in fits)
    assert np.all(np.abs(fits[1].values - fits[0].values) < 1e-3 * fits[0].errors)
    np.testing.assert_allclose(fits[1].errors, fits[0].errors, rtol=1e-4)


def test_protocols_without_sensitivities_get_central_differences():
    """A step-strain relaxation is not covered: its block is the central differences."""
    times = np.linspace(0.0, 4.0, 9)
    m = rf.models.Maxwell(modulus=2.0, relaxation_time=1.5)
    r = rf.protocols.StepStrain(amplitude=0.1, duration=4.0, n=9).run(m)
    d = rff.Dataset("StepStrain", "time", times, {"shear_stress": r.shear_stress},
                    {"shear_stress": np.full(9, 0.01)}, {"amplitude": 0.1})
    problem = rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"],
                             jacobian="sensitivity")
    assert dataset_jacobian(problem, problem.theta0, d) is None
    sens = problem.jacobian(problem.theta0)
    problem.jacobian_method = "central"
    assert np.array_equal(sens, problem.jacobian(problem.theta0))


def test_bad_input_is_named():
    from rheoframe.constitutive.derive import derive
    from rheoframe.solving.sensitivity import derive_sensitivity

    system = derive(rf.models.Maxwell, rf.Flow.simple_shear(1.0).shape)
    for wrt in ((), ("modulus", "modulus"), ("rate",), ("G",)):
        with pytest.raises(ValueError, match="wrt must name distinct parameters of Maxwell"):
            derive_sensitivity(system, wrt)
    with pytest.raises(ValueError, match="'sensitivity'"):
        rff.FitProblem("Maxwell", [_maxwell_point()], ["modulus"], jacobian="exact")
    with pytest.raises(ValueError, match="replayed trajectory of shape"):
        Replay(np.zeros((3, 2))).solve(None, np.zeros(2), np.zeros(1), np.zeros(4))


def _maxwell_point():
    return rff.Dataset("Startup", "strain", np.linspace(0, 1, 5),
                       {"shear_stress": np.zeros(5)}, settings={"rate": 1.0})


def test_maxwell_at_a_bound_gets_one_sided_output_differences():
    """At a bound the output map is differenced one-sided (second order): still the exact
    UCM derivatives."""
    rate, G, lam = 0.5, 2.0, 3.0
    strains = np.linspace(0.0, 3.0, 31)
    t = strains / rate
    d = rff.Dataset("Startup", "strain", strains, {"shear_stress": np.zeros(31)},
                    settings={"rate": rate})
    problem = rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"],
                             initial={"modulus": G, "relaxation_time": lam},
                             bounds={"relaxation_time": (lam, 10.0)}, solver=TIGHT,
                             jacobian="sensitivity")
    J = problem.jacobian(problem.theta0)
    e = np.exp(-t / lam)
    exact = np.column_stack([rate * lam * (1 - e), G * rate * ((1 - e) - (t / lam) * e)])
    np.testing.assert_allclose(J, exact, rtol=0, atol=1e-9 * np.abs(exact).max())


def test_planar_extension_startup_and_flow_curve_match_richardson_differences():
    """The other two covered protocols, a stretching startup (bounded steps) and steady
    planar extension, on the UCM (below the divergence at e = 1 / (2 lam))."""
    rate = 0.1
    maxwell = rf.models.Maxwell(modulus=2.0, relaxation_time=3.0)
    startup = rff.result_columns(rf.protocols.PlanarExtension(rate=rate, strain=1.0,
                                                              n=21).run(maxwell))
    rates = np.array([0.02, 0.05, 0.1, 0.14])
    steady = rff.result_columns(rf.protocols.ExtensionalFlowCurve(rates).run(maxwell))
    data = [rff.Dataset("PlanarExtension", "strain", startup["strain"],
                        {"stress_xx": startup["stress_xx"]}, settings={"rate": rate}),
            rff.Dataset("ExtensionalFlowCurve", "rate", rates,
                        {"stress_xx": steady["stress_xx"]})]
    for d in data:
        problem = rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"],
                                 initial={"modulus": 2.0, "relaxation_time": 3.0},
                                 solver=TIGHT, jacobian="sensitivity")
        assert dataset_jacobian(problem, problem.theta0, d) is not None
        J = problem.jacobian(problem.theta0)
        reference, spread = _richardson(problem, problem.theta0)
        scale = np.abs(reference).max(axis=0)
        assert np.all(spread.max(axis=0) < 1e-5 * scale)
        assert np.all(np.abs(J - reference).max(axis=0) < 1e-7 * scale)
