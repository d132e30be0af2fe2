"""Step strain: the exact instantaneous limit, relaxation closed forms, the finite ramp.

Tolerances: the instantaneous step is a matrix exponential (affine limits) or integrated at
rtol 1e-12 (its map is polynomial or exponential in the strain), so its state is checked to
1e-11.  Relaxations use RODAS5 at
rtol 1e-10: each step commits at most rtol of relative error and the decaying (contracting)
dynamics does not amplify it, so the global error is bounded by the sum of the local
tolerances, ``steps * (rtol |y| + atol + rtol scale_floor max|y|)`` (:func:`close`).
A ramp of duration T differs from the step by O(T / lambda).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rheoframe as rf
from rheoframe.constitutive.fields import Parameter, Scalar, SymmetricTensor
from rheoframe.constitutive.model import ConstitutiveModel
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel
from rheoframe.solving.bind import initial_state
from rheoframe.solving.step import (
    _layout,
    affine_step,
    instantaneous_step,
    integrated_step,
    step_system,
)

TIGHT = rf.Rosenbrock(rtol=1e-10)
MODELS = [Maxwell(), FluidityMaxwell(), TissueModel(p0=3.7), TissueModel(p0=4.0)]
IDS = ["Maxwell", "FluidityMaxwell", "Tissue3.7", "Tissue4.0"]


def close(actual, desired, r) -> None:
    """``actual == desired`` within the sum of the local error tolerances of run ``r``."""
    steps = r.info["stats"]["steps"]
    floor = TIGHT.atol + TIGHT.rtol * TIGHT.scale_floor * np.abs(desired).max()
    np.testing.assert_allclose(actual, desired, rtol=steps * TIGHT.rtol, atol=steps * floor)


def affine(sigma: np.ndarray, g0: float) -> np.ndarray:
    """``c -> F c F^T`` with ``c = sigma + I``, ``F = [[1, g0], [0, 1]]``, written for sigma
    (``F sigma F^T + F F^T - I``) so that no ``1 + g0^2 - 1`` cancels."""
    F = np.array([[1.0, g0], [0.0, 1.0]])
    return F @ sigma @ F.T + np.array([[g0**2, g0], [g0, 0.0]])


def fluidity_jump(m, g0: float) -> float:
    return 2 * m.beta / m.tau0 * (1 - np.exp(-g0))


@pytest.mark.parametrize("G, lam, g0", [(1.0, 1.0, 1e-3), (2.0, 0.5, 0.3), (0.7, 3.0, 5.0)])
def test_maxwell_relaxation_modulus(G, lam, g0):
    m = Maxwell(modulus=G, relaxation_time=lam)
    step = rf.protocols.StepStrain(g0, duration=10 * lam, n=81)
    r = step.run(m, solver=TIGHT)
    t = r.time / lam
    close(step.relaxation_modulus(r), G * np.exp(-t), r)
    close(r.relaxation_modulus, G * np.exp(-t), r)
    close(r.normal_stress_difference, G * g0**2 * np.exp(-t), r)
    np.testing.assert_allclose(r.info["step_state"]["orientation"], affine(np.zeros((2, 2)), g0),
                               rtol=1e-13, atol=0)
    assert np.all(r.strain == g0) and r.time[0] == 0.0


@pytest.mark.parametrize("g0", [1e-4, 0.5, 3.0])
def test_fluidity_maxwell_step_and_frozen_relaxation(g0):
    m = FluidityMaxwell(modulus=1.5, beta=2.0, tau0=0.7)
    r = rf.protocols.StepStrain(g0, duration=20.0, n=61).run(m, solver=TIGHT)
    a = fluidity_jump(m, g0)
    sigma = affine(np.zeros((2, 2)), g0)
    np.testing.assert_allclose(r.info["step_state"]["fluidity"], a, rtol=1e-11)
    np.testing.assert_allclose(r["fluidity"], r["fluidity"][0], rtol=1e-15)   # frozen (ulps)
    decay = np.exp(-a * r.time)[:, None, None]
    close(r["orientation"], sigma * decay, r)
    close(r.shear_stress, 1.5 * g0 * decay[:, 0, 0], r)


@pytest.mark.parametrize("p0", [3.7, 4.0])
@pytest.mark.parametrize("g0", [1e-3, 0.4, 2.0, 10.0])
def test_tissue_instantaneous_step_is_exact(p0, g0):
    """DESIGN §3: sigma maps affinely, p jumps by g0, a jumps to (2 beta/tau0)(1 - e^-g0)."""
    m = TissueModel(p0=p0)
    rest = m.rest_state()
    after = instantaneous_step(m, g0)
    expected = affine(rest["orientation"], g0)     # round-off of the exponential: 1e-15 of max
    np.testing.assert_allclose(after["orientation"], expected, rtol=1e-12,
                               atol=1e-14 * np.abs(expected).max())
    assert after["perimeter"] - rest["perimeter"] == pytest.approx(g0, rel=1e-12)
    assert after["fluidity"] == pytest.approx(fluidity_jump(m, g0), rel=1e-11)


def test_affine_map_from_a_deformed_state():
    """The limit is generic: from any conformation, c -> F c F^T."""
    m = TissueModel(p0=3.7)
    sigma = np.array([[0.2, 0.3], [0.3, -0.1]])
    start = {"perimeter": 3.9, "orientation": sigma, "fluidity": 0.5}
    after = instantaneous_step(m, 1.3, initial=start)
    np.testing.assert_allclose(after["orientation"], affine(sigma, 1.3), rtol=1e-12)
    assert after["perimeter"] == pytest.approx(3.9 + 1.3, rel=1e-14)
    # da/ds -> 2 beta/tau0 - a:  a = a_inf + (a0 - a_inf) e^-s
    assert after["fluidity"] == pytest.approx(4 + (0.5 - 4) * np.exp(-1.3), rel=1e-12)


@pytest.mark.parametrize("p0", [3.7, 4.0])
@pytest.mark.parametrize("g0", [0.05, 1.0, 4.0])
def test_tissue_relaxation_after_the_step(p0, g0):
    """After the step: a frozen, sigma = sigma+ e^{-a t}, and p solves the scalar ODE
    dp/dt = -(p - p0)(p - P(t))/tau_p with P(t) = p0* + alpha |sigma+|^2 e^{-2 a t}."""
    m = TissueModel(p0=p0)
    step = rf.protocols.StepStrain(g0, duration=30.0, n=81)
    r = step.run(m, solver=TIGHT)
    a = fluidity_jump(m, g0)
    sigma = affine(np.zeros((2, 2)), g0)
    p_plus = max(p0, m.p0_star) + g0
    np.testing.assert_allclose(r["fluidity"], r["fluidity"][0], rtol=1e-15)
    assert r["fluidity"][0] == pytest.approx(a, rel=1e-11)
    decay = np.exp(-a * r.time)[:, None, None]
    close(r["orientation"], sigma * decay, r)

    def dp(t, p):
        P = m.p0_star + m.alpha * np.sum(sigma**2) * np.exp(-2 * a * t)
        return -(p - m.p0) * (p - P) / m.tau_p

    ref = solve_ivp(dp, (0, r.time[-1]), [p_plus], method="Radau", t_eval=r.time,
                    rtol=1e-12, atol=1e-14).y[0]
    close(r["perimeter"], ref, r)
    # G(0+) = C (p+ - p0): the linear modulus C (p0* - p0) plus the step's own stiffening
    assert step.relaxation_modulus(r)[0] == pytest.approx(m.C * (p_plus - p0), rel=1e-12)


def test_maxwell_ramp_closed_form_and_linear_convergence():
    """A ramp of duration T at rate g0/T: G(t) = G (lambda/T)(1 - e^{-T/lambda}) e^{-t/lambda},
    t from the ramp's end, so G_ramp/G_step - 1 = -T/(2 lambda) + O(T^2)."""
    G, lam, g0 = 2.0, 0.5, 0.3
    m = Maxwell(modulus=G, relaxation_time=lam)
    for T in (1e-2, 1e-3, 1e-4):
        step = rf.protocols.StepStrain(g0, duration=5.0, n=41, ramp_time=T)
        r = step.run(m, solver=TIGHT)
        exact = G * lam / T * (1 - np.exp(-T / lam)) * np.exp(-r.time / lam)
        close(step.relaxation_modulus(r), exact, r)
        ratio = step.relaxation_modulus(r) / (G * np.exp(-r.time / lam)) - 1
        np.testing.assert_allclose(ratio, -T / (2 * lam), rtol=T / lam)


@pytest.mark.parametrize("p0", [3.7, 4.0])
def test_tissue_ramp_converges_linearly_to_the_step(p0):
    m = TissueModel(p0=p0)
    g0, solver = 1.0, rf.Rosenbrock(rtol=1e-11)
    ref = rf.protocols.StepStrain(g0, duration=10.0, n=41).run(m, solver=solver)
    errors = []
    for T in (1e-3, 1e-4, 1e-5):
        r = rf.protocols.StepStrain(g0, duration=10.0, n=41, ramp_time=T).run(m, solver=solver)
        errors.append(np.abs(r.shear_stress - ref.shear_stress).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 10.0, rtol=0.05)    # O(T), next order O(T / tau_p)
    assert errors[-1] < 1e-4 * np.abs(ref.shear_stress).max()


def test_limit_is_derived_once_per_class():
    assert step_system(TissueModel) is step_system(TissueModel)
    assert [str(e) for e in step_system(Maxwell).rhs] == ["2*orientation_xy",
                                                          "orientation_yy + 1", "0"]


def test_no_instantaneous_limit_is_a_clear_error():
    """tau0 = 0 makes the fluidity drive f = beta gd unbounded: no step without a ramp."""
    m = FluidityMaxwell(tau0=0.0)
    with pytest.raises(ValueError, match="fluidity.*finite ramp"):
        rf.protocols.StepStrain(0.5, 1.0).run(m)
    r = rf.protocols.StepStrain(0.5, 1.0, n=11, ramp_time=1e-3).run(m)
    assert np.all(np.isfinite(r.stress))


class Wrapped(rf.Material):
    """A material known only through respond: no symbolic law to take a limit of."""

    def __init__(self, inner):
        self.inner = inner

    def respond(self, flow, times, **options):
        return self.inner.respond(flow, times, **options)

    @property
    def parameters(self):
        return self.inner.parameters


def test_any_material_with_a_ramp():
    m = Maxwell()
    with pytest.raises(TypeError, match="finite ramp"):
        rf.protocols.StepStrain(0.5, 1.0).run(Wrapped(m))
    # a material that cannot restart from a state gets one FlowHistory instead of chained
    # phases: the same integration up to round-off
    step = rf.protocols.StepStrain(0.5, 1.0, n=11, ramp_time=1e-3)
    np.testing.assert_allclose(step.run(Wrapped(m)).stress, step.run(m).stress, rtol=1e-13,
                               atol=1e-16)


def test_solver_failure_names_the_protocol():
    step = rf.protocols.StepStrain(0.5, 10.0)
    with pytest.raises(rf.SolverError, match=r"StepStrain\(amplitude=0.5.*rate 0.*clock"):
        step.run(TissueModel(p0=3.7), solver=rf.Rosenbrock(max_steps=2))


def test_grid_and_round_trip(tmp_path):
    step = rf.protocols.StepStrain(0.2, duration=100.0, n=10, decades=4)
    t = step.times()
    assert t[0] == 0 and t[1] == pytest.approx(1e-2) and t[-1] == pytest.approx(100.0)
    assert np.allclose(np.diff(np.log10(t[1:])), 0.5)
    lin = rf.protocols.StepStrain(0.2, duration=100.0, n=11, spacing="linear").times()
    np.testing.assert_allclose(lin, np.arange(11) * 10.0)
    r = step.run(TissueModel(p0=3.7))
    again = rf.load(r.save(tmp_path / "step.npz"))
    np.testing.assert_array_equal(again.relaxation_modulus, step.relaxation_modulus(r))
    assert again.info["protocol"]["name"] == "StepStrain"


@pytest.mark.parametrize("kwargs, name", [
    ({"amplitude": 0.0}, "amplitude"), ({"amplitude": np.nan}, "amplitude"),
    ({"amplitude": -1.0}, "amplitude"), ({"duration": 0.0}, "duration"),
    ({"duration": np.inf}, "duration"), ({"n": 1}, "n"), ({"n": 2.5}, "n"),
    ({"ramp_time": 0.0}, "ramp_time"), ({"ramp_time": np.inf}, "ramp_time"),
    ({"spacing": "cubic"}, "spacing"), ({"decades": 0.0}, "decades")])
def test_invalid_arguments(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        rf.protocols.StepStrain(**{"amplitude": 0.1, "duration": 1.0, **kwargs})


def check_invariants(r, m):
    assert np.all(np.isfinite(r.stress))
    c = r["orientation"] + np.eye(2)
    assert np.all(c[:, 0, 0] + c[:, 1, 1] > 0)
    assert np.all(c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2 > 0)
    if "perimeter" in r:
        assert np.all(r["perimeter"] - m.p0 >= 0)
    if "fluidity" in r:
        assert np.all(r["fluidity"] >= 0)


@pytest.mark.parametrize("m", MODELS, ids=IDS)
@pytest.mark.parametrize("g0, rate", [(1e-4, None), (1e-2, None), (1.0, None), (10.0, None),
                                      (1e-4, 1e-9), (1e-4, 1e3), (10.0, 1e-9), (10.0, 1e3)])
def test_runs_clean(m, g0, rate):
    """No NaN, q >= 0, sigma + I positive definite: instantaneous steps and ramps at rates
    1e-9..1e3, amplitudes 1e-4..10."""
    ramp_time = None if rate is None else g0 / rate
    r = rf.protocols.StepStrain(g0, duration=100.0, n=41, ramp_time=ramp_time).run(m)
    check_invariants(r, m)


@pytest.mark.parametrize("m", MODELS, ids=IDS)
@pytest.mark.parametrize("g0", [1e-6, 0.5, 3.0, 50.0])
def test_affine_limit_exponential_matches_integration(m, g0):
    """Two methods for one step: the exact matrix exponential of the affine limit (what
    ``instantaneous_step`` uses for every shipped model) and DOP853 at rtol 1e-12."""
    system = step_system(type(m))
    assert system.affine is not None
    c = np.array([m.parameters[k] for k in system.parameters])
    y0 = _layout(m, system).pack(initial_state(m, None), m.parameters)
    exact = affine_step(system, y0, c, g0)
    integrated = integrated_step(system, y0, c, g0)
    np.testing.assert_allclose(exact, integrated, rtol=1e-11,
                               atol=1e-11 * np.abs(integrated).max())


class Saturating(ConstitutiveModel):
    """Maxwell stress plus a damage ``d`` driven by the strain itself, ``dd/dt = |gd| d (1 - d)``
    from ``d0``: its step limit ``dd/ds = d (1 - d)`` is not affine (logistic)."""

    orientation = SymmetricTensor("elastic strain, dimensionless")
    damage = Scalar("damage d, dimensionless")
    modulus = Parameter(1.0, "modulus G, stress", lower=0.0)
    relaxation_time = Parameter(1.0, "relaxation time lambda, time", lower=0.0)

    @staticmethod
    def evolution(state, par, kin):
        return {"orientation": 2 * kin.D - state.orientation / par.relaxation_time,
                "damage": kin.rate * state.damage * (1 - state.damage)}

    @staticmethod
    def stress(state, par):
        return par.modulus * (1 - state.damage) * state.orientation

    def rest_state(self):
        return {"orientation": np.zeros((2, 2)), "damage": 0.1}


def test_nonaffine_limit_is_integrated():
    """A logistic limit takes the DOP853 path; against its closed form
    ``d(s) = d0 e^s / (1 - d0 + d0 e^s)``."""
    m = Saturating()
    assert step_system(Saturating).affine is None
    for g0 in (0.3, 4.0):
        state = instantaneous_step(m, g0)
        d0 = 0.1
        assert state["damage"] == pytest.approx(d0 * np.exp(g0) / (1 - d0 + d0 * np.exp(g0)),
                                                rel=1e-11)
        np.testing.assert_allclose(state["orientation"], affine(np.zeros((2, 2)), g0),
                                   rtol=1e-11, atol=1e-12)
