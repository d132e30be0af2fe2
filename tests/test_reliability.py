"""Regression tests for the numerical defects of issue 8 (items 1-4).

Each test checks the physics against something independent of the framework's derivation:
closed forms (upper-convected Maxwell), the closed-form flow curve, or the tissue model's
component equations written out by hand below and integrated by scipy between the kinks of
``|gd|`` at a tight tolerance.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import rheoframe as rf
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel
from rheoframe.protocols import Oscillatory, Startup

SOLID = TissueModel(p0=3.7)
LIQUID = TissueModel(p0=4.0)


# --- an independent tissue model: the paper's component equations in simple shear --------

def _tissue_rhs(t, y, gd, m):
    """``y = (p, sxx, sxy, syy, a)`` under the shear rate ``gd(t)`` (upper-convected)."""
    p, sxx, sxy, syy, a = y
    g = gd(t)
    r = abs(g)
    f = m.beta * r / (1 + m.tau0 * r / 2)
    ss = sxx**2 + 2 * sxy**2 + syy**2
    return [r - (p - m.p0) * (p - m.p0_star - m.alpha * ss) / m.tau_p,
            2 * g * sxy - a * sxx,
            g * syy + g - a * sxy,
            -a * syy,
            r * (f - a)]


def _tissue_reference(m, g0, w, times, y0):
    """States ``(n, 5)`` at ``times`` (from ``t = 0`` in state ``y0``) under
    ``gamma = g0 sin(w t)``: DOP853 at rtol 1e-13 on each interval between kinks of |gd|."""
    half = np.pi / w
    kinks = (np.arange(0.0, times[-1] / half + 1.0) + 0.5) * half
    edges = np.concatenate([[0.0], kinks[kinks < times[-1]], [times[-1]]])
    y, out = np.asarray(y0, dtype=float), np.full((times.size, 5), np.nan)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sel = (times >= a) & (times <= b)
        sol = solve_ivp(_tissue_rhs, (a, b), y, method="DOP853", rtol=1e-13,
                        atol=1e-15 * min(g0, 1.0) ** 2,
                        t_eval=np.union1d(times[sel], [a, b]),
                        args=(lambda t: g0 * w * np.cos(w * t), m))
        assert sol.success
        hit = np.isin(sol.t, times[sel])
        out[np.searchsorted(times, sol.t[hit])] = sol.y.T[hit]
        y = sol.y[:, -1]
    return out


def _shear_stress(m, Y):
    """``Sigma_xy = C (p - p0) sxy`` of reference states."""
    return m.C * (Y[:, 0] - m.p0) * Y[:, 2]


def _rest(m):
    return [max(m.p0, m.p0_star), 0.0, 0.0, 0.0, 0.0]


def _maxwell_startup(m, rate, t):
    """UCM startup from rest: shear stress and N1 in closed form."""
    lam, G = m.relaxation_time, m.modulus
    x = t / lam
    shear = G * lam * rate * -np.expm1(-x)
    n1 = 2 * G * (lam * rate) ** 2 * (-np.expm1(-x) - x * np.exp(-x))
    return shear, n1


# --- item 1: outputs that do not start at t = 0 -------------------------------------------

FLOWS = [rf.Flow.simple_shear(1e-2), rf.Flow.oscillatory_shear(0.5, 1.0),
         rf.Flow.planar_extension(0.05)]


@pytest.mark.parametrize("model", [SOLID, LIQUID, Maxwell(), FluidityMaxwell()],
                         ids=["solid", "liquid", "Maxwell", "FluidityMaxwell"])
@pytest.mark.parametrize("flow", FLOWS, ids=lambda f: f.name)
def test_outputs_after_zero_are_the_values_of_the_run_from_zero(model, flow):
    """The flow is switched on at t = 0 whatever the first output time: the values at
    [5, 10] are those of the run asked for [0, 5, 10] (the same steps: bit for bit)."""
    late = model.respond(flow, [5.0, 10.0])
    full = model.respond(flow, [0.0, 5.0, 10.0])
    np.testing.assert_array_equal(late.stress, full.stress[1:])
    for name in late.fields:
        np.testing.assert_array_equal(late[name], full[name][1:])
    np.testing.assert_array_equal(late.time, [5.0, 10.0])
    np.testing.assert_array_equal(late.strain, flow.strain(np.array([5.0, 10.0])))


@settings(max_examples=10)
@given(start=st.floats(0.01, 50.0), rate=st.floats(1e-3, 10.0))
def test_maxwell_outputs_after_zero_match_the_closed_form(start, rate):
    m = Maxwell(modulus=2.0, relaxation_time=3.0)
    t = start + np.array([0.0, 1.0, 5.0])
    r = m.respond(rf.Flow.simple_shear(rate), t)
    shear, n1 = _maxwell_startup(m, rate, t)
    np.testing.assert_allclose(r.shear_stress, shear, rtol=1e-6)
    np.testing.assert_allclose(r.normal_stress_difference, n1, rtol=1e-6)


def test_scipy_reference_also_starts_at_zero():
    m = Maxwell()
    flow = rf.Flow.simple_shear(0.1)
    late = m.respond(flow, [2.0, 4.0], solver=rf.Scipy(rtol=1e-10))
    shear, _ = _maxwell_startup(m, 0.1, np.array([2.0, 4.0]))
    np.testing.assert_allclose(late.shear_stress, shear, rtol=1e-8)


# --- item 2: tolerances that scale with the response ----------------------------------------

@settings(max_examples=12)
@given(log_rate=st.floats(-9, 3))
def test_maxwell_startup_accurate_at_any_rate(log_rate):
    """Stress ~ rate and N1 ~ rate^2 down to 1e-9 (N1 ~ 1e-18): both to rtol relative to
    their own scale, against the closed form (an absolute tolerance would swamp them)."""
    rate = 10.0**log_rate
    m = Maxwell(modulus=1.5, relaxation_time=0.7)
    proto = Startup(rate=rate, strain=20.0 * 0.7 * rate, n=41)
    r = proto.run(m)
    shear, n1 = _maxwell_startup(m, rate, r.time)
    assert np.abs(r.shear_stress - shear).max() <= 1e-6 * np.abs(shear).max()
    assert np.abs(r.normal_stress_difference - n1).max() <= 1e-6 * np.abs(n1).max()


@pytest.mark.parametrize("g0", [1e-10, 1e-7, 1e-3, 10.0])
def test_maxwell_oscillation_closed_form_at_any_amplitude(g0):
    m = Maxwell(modulus=1.5, relaxation_time=0.5)
    res = Oscillatory(g0, 3.0).run(m)
    wl = 1.5
    assert res.storage_modulus == pytest.approx(1.5 * wl**2 / (1 + wl**2), rel=1e-6)
    assert res.loss_modulus == pytest.approx(1.5 * wl / (1 + wl**2), rel=1e-6)


@pytest.mark.parametrize("model", [SOLID, LIQUID, FluidityMaxwell()],
                         ids=["solid", "liquid", "FluidityMaxwell"])
@pytest.mark.parametrize("g0", [1e-10, 1e-8, 1e-7, 1e-6, 1e-5])
def test_small_amplitude_oscillation_is_periodic_and_linear(model, g0):
    """Down to 1e-10 the periodic state is found (no "not periodic"), the stress has no
    constant offset (the shooting leaves the orientation's slow mean mode alone), and G'
    is the linear modulus up to the O(g0) |gd|-driven shifts."""
    from rheoframe.solving.linear import linear_moduli

    res = Oscillatory(g0, 1.0).run(model)
    S = res.response.shear_stress
    amplitude = np.abs(S).max()
    assert res.periodicity <= 1e-6
    assert abs(S[:-1].mean()) <= 1e-6 * amplitude          # no offset (open grid: exact 0)
    Gp, Gpp = (x[0] for x in linear_moduli(model, [1.0]))
    if Gp > 0:    # a solid: G' -> G0, and the signal is the harmonic response |G*| g0
        assert res.storage_modulus == pytest.approx(Gp, rel=10 * g0 + 1e-6)
        assert amplitude == pytest.approx(abs(complex(Gp, Gpp)) * g0, rel=10 * g0 + 1e-6)
    else:         # the liquid: stress ~ (p - p0) sxy ~ g0^2, the same shape up to O(g0)
        twice = Oscillatory(2 * g0, 1.0).run(model).response.shear_stress
        np.testing.assert_allclose(twice, 4 * S, rtol=0,
                                   atol=(10 * g0 + 1e-6) * np.abs(twice).max())


@pytest.mark.parametrize("g0", [1e-9, 1e-6])
def test_tiny_amplitude_transient_matches_independent_solution(g0):
    """From rest at g0 = 1e-9 the stress (~1e-10) is accurate to 1e-6 of its amplitude."""
    t = np.linspace(0.0, 4 * np.pi, 129)
    r = SOLID.respond(rf.Flow.oscillatory_shear(g0, 1.0), t)
    ref = _shear_stress(SOLID, _tissue_reference(SOLID, g0, 1.0, t, _rest(SOLID)))
    assert np.abs(r.shear_stress - ref).max() <= 1e-6 * np.abs(ref).max()


@pytest.mark.parametrize("stress", [1e-12, 1e-9, 1e-3])
def test_maxwell_creep_at_tiny_stress(stress):
    """UCM creep: gamma = S0/G + S0 t/(G lam) at any stress (the stress jump's bracket once
    started at a step strain of 1e-6 and refined from a zero step: "strain = 0.0")."""
    from rheoframe.protocols import Creep

    m = Maxwell(modulus=2.0, relaxation_time=0.5)
    r = Creep(stress=stress, duration=10.0, n=11).run(m)
    np.testing.assert_allclose(r.strain, stress / 2.0 + stress * r.time / 1.0, rtol=1e-8)


def test_tissue_creep_at_tiny_stress_jumps_elastically():
    """The solid's instantaneous strain under a tiny stress is S0 / G0, G0 = C (p0* - p0)."""
    from rheoframe.protocols import Creep

    r = Creep(stress=1e-10, duration=1.0, n=5).run(SOLID)
    assert r.strain[0] == pytest.approx(1e-10 / SOLID.modulus, rel=1e-6)


# --- item 3: the kinks of |gd| in oscillatory shear --------------------------------------

def test_kinks_are_the_zeros_of_the_rate():
    flow = rf.Flow.oscillatory_shear(0.3, 2.5)
    k = flow.kinks(0.0, 10.0)
    assert k.size == int(10.0 * 2.5 / np.pi + 0.5)
    np.testing.assert_allclose(np.cos(2.5 * k), 0.0, atol=1e-14)
    assert np.all(np.diff(k) > 0) and k[0] > 0 and k[-1] < 10.0
    assert flow.kinks(k[0], k[1]).size == 0                 # open interval
    assert rf.Flow.simple_shear(1.0).kinks(0.0, 10.0).size == 0


@pytest.mark.parametrize("model", [SOLID, LIQUID], ids=["solid", "liquid"])
@pytest.mark.parametrize("g0,w", [(1e-3, 1.0), (0.1, 1.0), (1.0, 1.0), (10.0, 1.0),
                                  (1.0, 20.0)])
def test_oscillatory_transient_from_rest_at_default_settings(model, g0, w):
    """Default solver, four periods from rest: 1e-6 of the stress amplitude against the
    independent solution (a step straddling a kink of |gd| loses the method's order and
    gave ~1e-5)."""
    t = np.linspace(0.0, 8 * np.pi / w, 257)
    r = model.respond(rf.Flow.oscillatory_shear(g0, w), t)
    ref = _shear_stress(model, _tissue_reference(model, g0, w, t, _rest(model)))
    assert np.abs(r.shear_stress - ref).max() <= 1e-6 * np.abs(ref).max()


@pytest.mark.parametrize("model", [SOLID, LIQUID], ids=["solid", "liquid"])
@pytest.mark.parametrize("g0", [1e-6, 1e-2, 1.0, 5.0])
def test_periodic_state_against_independent_solution(model, g0):
    """The independent solution from the periodic state the protocol found reproduces the
    analysed period and returns to that state, to 1e-6 of the stress amplitude."""
    res = Oscillatory(g0, 1.0).run(model)
    r = res.response
    y0 = [r["perimeter"][0], *r["orientation"][0, [0, 0, 1], [0, 1, 1]], r["fluidity"][0]]
    ref = _shear_stress(model, _tissue_reference(model, g0, 1.0, r.time - r.time[0], y0))
    amplitude = np.abs(ref).max()
    assert np.abs(r.shear_stress - ref).max() <= 1e-6 * amplitude
    assert abs(ref[-1] - ref[0]) <= 1e-6 * amplitude


# --- item 4: long startups ----------------------------------------------------------------

@pytest.mark.parametrize("model", [SOLID, LIQUID, FluidityMaxwell()],
                         ids=["solid", "liquid", "FluidityMaxwell"])
@pytest.mark.parametrize("strain", [1e5, 1e6])
def test_long_startup_ends_on_the_flow_curve(model, strain):
    """Startup(rate=1e-3, strain=1e5) failed with a step-size underflow at clock 0 (the
    smallest step was tied to the end of the run)."""
    r = Startup(rate=1e-3, strain=strain, n=11).run(model)
    steady = model.steady_state(rf.Flow.simple_shear(1e-3))
    assert r.time[-1] == pytest.approx(strain / 1e-3)
    np.testing.assert_allclose(r.stress[-1], steady.stress, rtol=1e-6,
                               atol=1e-9 * np.abs(steady.stress).max())


@settings(max_examples=8)
@given(log_rate=st.floats(-9, 3))
def test_long_startup_at_any_rate(log_rate):
    rate = 10.0**log_rate
    r = Startup(rate=rate, strain=1e6, n=3).run(SOLID)
    steady = SOLID.steady_state(rf.Flow.simple_shear(rate))
    np.testing.assert_allclose(r.stress[-1], steady.stress, rtol=1e-6,
                               atol=1e-9 * np.abs(steady.stress).max())
