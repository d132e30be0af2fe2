"""Creep (stress-controlled shear): closed forms, agreement with the flow curve, arrest below
yield, the slow approach to flow just above it, invariants and errors.

Tolerances: the creep is integrated by LSODA at rtol 1e-10 on a reduced ODE whose rate comes
from an exact (affine-branch) root, so states and strains carry ``O(10 rtol)`` relative error
(the Maxwell closed form is checked to 1e-8).  A steady rate is reached exponentially in
time, so after many relaxation times the creep rate equals the flow-curve rate to well
below 1e-6.  Below yield the rate decays as ``A / t`` with power-law corrections (measured:
``2.5e-4`` relative at ``t = 1e7``, ``5e-6`` at ``1e9``), hence the 2e-3 there.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

import rheoframe as rf
from rheoframe.constitutive.fields import Parameter, SymmetricTensor
from rheoframe.constitutive.model import ConstitutiveModel
from rheoframe.constitutive.tensor import double_dot
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel
from rheoframe.solving.creep import CreepError, creep, step_for_stress
from rheoframe.solving.step import instantaneous_step

MODELS = [Maxwell(), FluidityMaxwell(), TissueModel(p0=3.7), TissueModel(p0=4.0)]
IDS = ["Maxwell", "FluidityMaxwell", "Tissue3.7", "Tissue4.0"]
TISSUES = [TissueModel(p0=3.7), TissueModel(p0=4.0)]


def yield_stress(m) -> float:
    """Dynamic yield stress: the flow curve's limit as the rate goes to 0."""
    if isinstance(m, TissueModel):
        return m.yield_stress
    if isinstance(m, FluidityMaxwell):
        return m.modulus / m.beta
    return 0.0


def flow_curve_rate(m, stress: float) -> float:
    """The rate at which ``FlowCurve`` gives ``stress`` (closed forms, inverted by Brent)."""
    def excess(rate):
        return rf.protocols.FlowCurve([rate]).run(m).shear_stress[0] - stress
    return brentq(excess, 1e-12, 1e6, xtol=1e-300, rtol=1e-15)


def arrested_sxy(m: TissueModel, stress: float) -> float:
    """``sxy`` of the arrested state: ``sxx = 2 sxy^2`` (``gd = a sxy`` with ``gd -> 0``),
    ``p`` slaved, ``p - p0 = max(0, p0* - p0 + alpha sigma:sigma)``, ``C (p - p0) sxy = S0``."""
    def excess(s):
        q = max(0.0, m.p0_star - m.p0 + m.alpha * (4 * s**4 + 2 * s**2))
        return m.C * q * s - stress
    return brentq(excess, 1e-12, 10.0, xtol=1e-15)


@pytest.mark.parametrize("G, lam, S0", [(1.0, 1.0, 0.5), (2.0, 0.5, 1e-4), (0.7, 3.0, 30.0)])
def test_maxwell_closed_form(G, lam, S0):
    m = Maxwell(modulus=G, relaxation_time=lam)
    creep = rf.protocols.Creep(S0, duration=20 * lam, n=61)
    r = creep.run(m)
    t = creep.times()
    np.testing.assert_allclose(r.strain, S0 / G + S0 * t / (G * lam), rtol=1e-8, atol=0)
    np.testing.assert_allclose(creep.rate(r), S0 / (G * lam), rtol=1e-8)
    np.testing.assert_allclose(creep.compliance(r), 1 / G + t / (G * lam), rtol=1e-8)
    np.testing.assert_allclose(r.shear_stress, S0, rtol=1e-9)
    assert r.info["step_strain"] == pytest.approx(S0 / G, rel=1e-13)
    assert r.info["constraint_error"] < 1e-9


@pytest.mark.parametrize("m", MODELS, ids=IDS)
def test_creep_reaches_the_flow_curve_rate(m):
    S0 = 2 * yield_stress(m) or 0.5
    creep = rf.protocols.Creep(S0, duration=2000.0, n=41)
    rate = creep.rate(creep.run(m))
    assert rate[-1] == pytest.approx(flow_curve_rate(m, S0), rel=1e-6)


@pytest.mark.parametrize("m", MODELS, ids=IDS)
def test_stress_jump_is_the_exact_step(m):
    S0 = 0.5 * yield_stress(m) or 0.5
    g0, state = step_for_stress(m, S0)
    r = rf.protocols.Creep(S0, duration=1.0, n=3).run(m)
    assert r.strain[0] == pytest.approx(g0, rel=1e-14)
    for name, value in instantaneous_step(m, g0).items():
        np.testing.assert_allclose(r[name][0], value, rtol=1e-14, atol=1e-300)
        np.testing.assert_allclose(state[name], value, rtol=0, atol=0)
    assert r.shear_stress[0] == pytest.approx(S0, rel=1e-12)


@pytest.mark.parametrize("m", TISSUES, ids=IDS[2:])
def test_tissue_arrests_below_yield(m):
    """Below yield the fluidity ages, ``a ~ 1/t``, the rate decays as ``A / t`` with
    ``A = 1 / (1 - beta sxy)`` (``sxy`` of the arrested state): logarithmic creep, whose
    strain grows by ``A ln 10`` a decade, never linearly."""
    S0 = 0.3 * m.yield_stress
    creep = rf.protocols.Creep(S0, duration=1e7, n=81, decades=10)
    r = creep.run(m)
    t, rate = creep.times(), creep.rate(r)
    A = 1 / (1 - m.beta * arrested_sxy(m, S0))
    assert t[-1] * rate[-1] == pytest.approx(A, rel=2e-3)
    per_decade = np.diff(r.strain[-17::8])                   # last two decades
    np.testing.assert_allclose(per_decade, A * np.log(10), rtol=2e-2)
    assert np.all(np.diff(rate[1:]) < 0)


@pytest.mark.parametrize("m", TISSUES, ids=IDS[2:])
def test_tissue_flows_above_yield(m):
    S0 = 1.2 * m.yield_stress
    creep = rf.protocols.Creep(S0, duration=1e5, n=61)
    r = creep.run(m)
    rate, steady = creep.rate(r), flow_curve_rate(m, S0)
    assert rate[-1] == pytest.approx(steady, rel=1e-6)
    assert r.strain[-1] > 0.9 * steady * creep.duration


def settling_time(m, eps: float) -> float:
    """First output time after which the rate stays within 10 % of the flow-curve rate, at
    ``S0 = (1 + eps) Sigma_Y``."""
    S0 = (1 + eps) * m.yield_stress
    creep = rf.protocols.Creep(S0, duration=1e7, n=121, decades=12)
    rate = creep.rate(creep.run(m))
    far = np.abs(rate / flow_curve_rate(m, S0) - 1) > 0.1
    assert not far[-1]
    assert np.all(np.diff(rate[1:]) < 1e-7 * rate[2:])      # monotone: no delayed yielding
    return creep.times()[np.nonzero(far)[0].max() + 1]


@pytest.mark.parametrize("m", TISSUES, ids=IDS[2:])
def test_slow_approach_to_flow_just_above_yield(m):
    """No delayed yielding: the stress jump pre-fluidises (``a(0+) = 2 beta (1 - e^-g0)`` is
    above the steady fluidity), so the rate decays monotonically to the flow-curve rate.
    Near ``Sigma_Y`` it lingers in logarithmic creep, ``gd ~ A/t``, until ``A/t`` meets the
    steady rate ``~ (S0 - Sigma_Y)``: a settling time ``~ (S0/Sigma_Y - 1)^-2``."""
    times = [settling_time(m, eps) for eps in (0.3, 0.1, 0.03)]
    exponents = np.log(np.array(times[1:]) / times[:-1]) / np.log(0.3 / 0.1)
    np.testing.assert_allclose(exponents, 2.0, atol=0.5)


@pytest.mark.parametrize("m", MODELS, ids=IDS)
@pytest.mark.parametrize("fraction", [1e-4, 1.0, 10.0])
def test_invariants_over_stresses(m, fraction):
    S0 = fraction * (yield_stress(m) or 1.0)
    r = rf.protocols.Creep(S0, duration=1e3, n=41).run(m)
    assert all(np.all(np.isfinite(v)) for v in r.fields.values())
    assert np.all(np.isfinite(r.stress)) and np.all(np.isfinite(r.rate))
    conformation = r["orientation"] + np.eye(2)
    assert np.all(np.linalg.eigvalsh(conformation)[:, 0] > 0)
    if isinstance(m, TissueModel):
        assert np.all(r["perimeter"] - m.p0 >= 0)
        assert np.all(r["fluidity"] >= 0)
    np.testing.assert_allclose(r.shear_stress, S0, rtol=1e-8)
    assert r.info["constraint_error"] < 1e-8


def test_response_round_trips(tmp_path):
    r = rf.protocols.Creep(0.3, duration=10.0, n=11).run(TissueModel(p0=3.7))
    back = rf.load(r.save(tmp_path / "creep.npz"))
    np.testing.assert_array_equal(back.strain, r.strain)
    assert back.info["protocol"]["name"] == "Creep"
    assert np.array_equal(back.rate, r.rate)


@pytest.mark.parametrize("kwargs, match", [
    ({"stress": 0.0, "duration": 1.0}, "stress"),
    ({"stress": -1.0, "duration": 1.0}, "stress"),
    ({"stress": np.nan, "duration": 1.0}, "stress"),
    ({"stress": 1.0, "duration": 0.0}, "duration"),
    ({"stress": 1.0, "duration": 1.0, "n": 1}, "n ="),
    ({"stress": 1.0, "duration": 1.0, "spacing": "cubic"}, "spacing"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rf.protocols.Creep(**kwargs)


def test_needs_a_material_that_declares_stress_control():
    class Other:
        parameters = {}

    with pytest.raises(TypeError, match="must be a rheoframe Material"):
        rf.protocols.Creep(1.0, 1.0).run(Other())

    class StrainOnly(rf.Material):
        parameters = {}

        def respond(self, flow, times, **options):
            raise AssertionError("never asked")

    with pytest.raises(rf.NotSupported, match="stress_control"):
        rf.protocols.Creep(1.0, 1.0).run(StrainOnly())


class Softening(ConstitutiveModel):
    """Maxwell kinematics with a stress ``G sigma / (1 + sigma:sigma)`` that softens at large
    strain: a step holds at most ``0.325 G``, steady flow at most ``0.287 G``."""

    orientation = SymmetricTensor("elastic strain, dimensionless")
    modulus = Parameter(1.0, "modulus G, stress", lower=0.0)
    relaxation_time = Parameter(1.0, "relaxation time lambda, time", lower=0.0)

    @staticmethod
    def evolution(state, par, kin):
        return {"orientation": 2 * kin.D - state.orientation / par.relaxation_time}

    @staticmethod
    def stress(state, par):
        sigma = state.orientation
        return par.modulus * sigma / (1 + double_dot(sigma, sigma))

    def rest_state(self):
        return {"orientation": np.zeros((2, 2))}


def test_unsupportable_stresses_raise():
    m = Softening()
    with pytest.raises(CreepError, match=r"Creep\(stress=1.0.*cannot support.*t = 0\+"):
        rf.protocols.Creep(1.0, 100.0, n=21).run(m)
    with pytest.raises(CreepError, match=r"Creep\(stress=0.3.*no shear rate.*at t = 1\.5"):
        rf.protocols.Creep(0.3, 100.0, n=21).run(m)
    r = rf.protocols.Creep(0.2, 100.0, n=21).run(m)
    assert r.rate[-1] == pytest.approx(0.2215641935722, rel=1e-8)


@pytest.mark.parametrize("m, stress", [(FluidityMaxwell(), 0.5), (TissueModel(p0=3.7), 1e-3)],
                         ids=["fluid", "solid-vanishing-rate"])
def test_creep_work_is_bounded(m, stress):
    """Durations of 1e300 stalled LSODA for minutes (a fuzz case), and a vanishing rate made
    Brent's fallback raise a bare RuntimeError: both end in a CreepError naming the time."""
    with pytest.raises(CreepError, match=r"Creep\(stress=.*gave up at t = .*evaluations"):
        rf.protocols.Creep(stress, 1e300, n=40).run(m)


def test_creep_evaluation_bound_is_a_parameter():
    times = np.linspace(0.0, 10.0, 11)
    r = creep(Maxwell(), 0.5, times)
    assert r.info["stats"]["rhs_evaluations"] < 3000
    with pytest.raises(CreepError, match="after 20 right-hand-side"):
        creep(Maxwell(), 0.5, times, max_evaluations=20)


# --- issue 16: long creeps above yield settle on the flow curve; unholdable stresses -----

PAPER_SOLIDS = [3.5, 3.7, 3.8]                  # paper p0 values below p0* = 3.85
PAPER_LIQUIDS = [3.85, 3.95, 4.0]


def holding_drift(m: TissueModel, stress: float) -> tuple[float, float]:
    """``d Sigma_xy / dt`` at zero rate right after the stress jump of a tissue *liquid*
    (``p0 >= p0*``), and its change per unit reverse rate, written out by hand from the
    paper's equations: after a step ``g`` from rest, ``sigma = [[g^2, g], [g, 0]]``,
    ``p = p0 + g``, ``a = 2 beta (1 - exp(-g))``, so ``S0 = C g^2``.  Then
    ``dp/dt = |gd| - (p - p0)(p - p0* - alpha sigma:sigma) / tau_p`` and
    ``dsxy/dt = gd (syy + 1) - a sxy`` give the two numbers."""
    g = np.sqrt(stress / m.C)
    p, sxy = m.p0 + g, g
    ss = g**4 + 2 * g**2
    a = 2 * m.beta * (1 - np.exp(-g))
    dp = -(p - m.p0) * (p - m.p0_star - m.alpha * ss) / m.tau_p
    drift = m.C * (dp * sxy + (p - m.p0) * (-a * sxy))
    reverse = m.C * (1.0 * sxy + (p - m.p0) * -1.0)     # gd = -1: |gd| = 1, syy + 1 = 1
    return drift, reverse


@pytest.mark.slow
@pytest.mark.parametrize("p0", PAPER_SOLIDS + PAPER_LIQUIDS)
@pytest.mark.parametrize("rate", [1e-2, 1.0, 10.0])
@pytest.mark.parametrize("duration", [1e5, 1e10])
def test_long_creep_settles_on_the_flow_curve(p0, rate, duration):
    """A creep at the flow-curve stress of ``rate`` ends at ``rate`` to 1e-6, for durations
    up to 1e10 (a regression: at 1e10 LSODA stalled in steady flow and the work bound
    raised ``gave up at t = 4.9e9``).  Liquids above their holdable stress are tested
    below."""
    m = TissueModel(p0=p0)
    stress = float(rf.protocols.FlowCurve([rate]).run(m).shear_stress[0])
    if p0 >= m.p0_star and holding_drift(m, stress)[0] > 0:
        pytest.skip("above the liquid's holdable stress: test_unholdable_stress_raises")
    if rate * duration < 1e4:
        pytest.skip("too short to settle (the steady rate is reached after strain ~1e3)")
    r = rf.protocols.Creep(stress=stress, duration=duration, n=41).run(m)
    assert r.rate[-1] == pytest.approx(rate, rel=1e-6)
    assert r.info["constraint_error"] < 1e-8


def test_long_creep_at_the_issue_stress():
    """The issue's case: ``Creep(stress=0.214, duration=1e10)`` on ``TissueModel(p0=3.7)``
    settles on the flow curve (the rate there by Brent on ``FlowCurve``)."""
    m = TissueModel(p0=3.7)
    r = rf.protocols.Creep(stress=0.214, duration=1e10, n=31).run(m)
    assert r.rate[-1] == pytest.approx(flow_curve_rate(m, 0.214), rel=1e-6)


def test_holding_drift_by_hand_matches_the_compiled_system():
    """The hand-written drift of :func:`holding_drift` is the compiled ``stress_rate`` (so
    the test below decides holdability independently of the creep driver)."""
    from rheoframe.flow import Flow
    from rheoframe.solving.bind import bind

    for p0, stress in [(3.85, 1.0), (4.0, 5.7), (3.95, 0.3)]:
        m = TissueModel(p0=p0)
        g0, state = step_for_stress(m, stress)
        assert g0 == pytest.approx(np.sqrt(stress), rel=1e-10)
        bound = bind(m, Flow.simple_shear(0.0), state, clock="time")
        system, c, y = bound.system, bound.constants.copy(), bound.y0
        out = np.empty((2, 2))
        system.stress_rate(y, c, out)                          # c[-1] = rate = 0
        drift, reverse = holding_drift(m, stress)
        assert out[0, 1] == pytest.approx(drift, rel=1e-9, abs=1e-12 * stress)
        c[-1] = -1.0
        system.stress_rate(y, c, out)
        assert out[0, 1] - drift == pytest.approx(reverse, abs=1e-9 * max(abs(drift), 1.0))


@pytest.mark.parametrize("p0", PAPER_LIQUIDS)
@pytest.mark.parametrize("rate", [1.0, 1.5, 3.0, 10.0])
def test_unholdable_stress_raises(p0, rate):
    """For a liquid the reverse-rate slope of ``d Sigma/dt`` vanishes right after the jump
    (``p - p0 = sigma_xy``), so a stress whose drift is positive cannot be held: a
    ``CreepError`` that says so; one whose drift is negative creeps (decided by hand)."""
    m = TissueModel(p0=p0)
    stress = float(rf.protocols.FlowCurve([rate]).run(m).shear_stress[0])
    drift, reverse = holding_drift(m, stress)
    assert reverse == pytest.approx(0.0, abs=1e-12 * stress)
    creep = rf.protocols.Creep(stress=stress, duration=100.0, n=11)
    if drift > 0:
        with pytest.raises(CreepError, match=r"Creep\(stress=.*cannot be held after the jump"):
            creep.run(m)
    else:
        assert np.all(np.isfinite(creep.run(m).strain))
