"""Planar extension ``L = diag(e, -e)``: component equations, closed forms, protocols.

Tolerances follow the numerics: steady states by verified integration are Newton roots
polished to 1e-10 relative, so closed forms agree to 1e-9; transients use the default
``rtol = 1e-7``, whose global relative error stays below 1e-6 for a decaying approach and
grows by about ``rtol`` per e-fold of an exponentially growing stretch (1e-5 allows 100).
"""

import re

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

import rheoframe as rf
from rheoframe.constitutive.derive import RATE, SIGNED_RATE, derive
from rheoframe.material import Material
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel
from rheoframe.protocols import ExtensionalFlowCurve, PlanarExtension
from rheoframe.protocols.extension import extensional_viscosity

EXTENSION = rf.Flow.planar_extension(1.0).shape
LAM = 2.0                                          # Maxwell relaxation time: e_c = 1/(2 LAM)
MODELS = [  # (model, critical rate: steady states exist for e < e_c)
    pytest.param(Maxwell(modulus=1.5, relaxation_time=LAM), 0.5 / LAM, id="Maxwell"),
    pytest.param(FluidityMaxwell(), 1.0, id="FluidityMaxwell"),      # (beta - 1)/tau0
    pytest.param(TissueModel(p0=3.7), 1.0, id="Tissue-3.7"),
    pytest.param(TissueModel(p0=4.0), 1.0, id="Tissue-4.0"),
]


def _rates(critical, n=10):
    """From 1e-9 to just below the divergence."""
    return np.concatenate([np.geomspace(1e-9, 0.9 * critical, n - 1), [0.999 * critical]])


def _raw(model_cls):
    system = derive(model_cls, EXTENSION, clock="time", transform=False)
    rhs = {str(y): f.subs(SIGNED_RATE, RATE) for y, f in zip(system.y, system.rhs, strict=True)}
    return rhs, dict(zip(system.parameters, system.c, strict=True))


def _check_invariants(result, model):
    assert np.all(np.isfinite(result.stress))
    c = result["orientation"] + np.eye(2)
    assert np.all(np.linalg.eigvalsh(c)[:, 0] > 0)             # sigma + I positive definite
    if "perimeter" in result:
        assert np.all(result["perimeter"] - model.p0 >= 0)      # q = p - p0 >= 0
    if "fluidity" in result:
        assert np.all(result["fluidity"] >= 0)


# --- the derived component equations -------------------------------------------------------

def test_component_equations():
    """UCM: dsxx/dt = 2e(1 + sxx) - sxx/lambda, dsyy/dt = -2e(1 + syy) - syy/lambda; the
    fluidity and tissue models are driven by the invariant rate 2e."""
    sxx, sxy, syy, p, a = sp.symbols(
        "orientation_xx orientation_xy orientation_yy perimeter fluidity", real=True)
    e = RATE
    rhs, par = _raw(Maxwell)
    lam = par["relaxation_time"]
    assert sp.simplify(rhs["orientation_xx"] - (2 * e * (1 + sxx) - sxx / lam)) == 0
    assert sp.simplify(rhs["orientation_yy"] - (-2 * e * (1 + syy) - syy / lam)) == 0
    assert sp.simplify(rhs["orientation_xy"] + sxy / lam) == 0
    rhs, par = _raw(TissueModel)
    P = par["p0_star"] + par["alpha"] * (sxx**2 + 2 * sxy**2 + syy**2)
    f = par["beta"] * 2 * e / (1 + par["tau0"] * e)                # f(gd = 2e)
    expected = {
        "perimeter": 2 * e - (p - par["p0"]) * (p - P) / par["tau_p"],
        "orientation_xx": 2 * e * (1 + sxx) - a * sxx,
        "orientation_yy": -2 * e * (1 + syy) - a * syy,
        "orientation_xy": -a * sxy,
        "fluidity": 2 * e * (f - a),
    }
    for name, expr in expected.items():
        assert sp.simplify(rhs[name] - expr) == 0, name
    rhs, par = _raw(FluidityMaxwell)
    assert sp.simplify(rhs["fluidity"] - expected["fluidity"]) == 0


# --- UCM acceptance ------------------------------------------------------------------------

def test_ucm_steady_flow_curve_and_divergence():
    G = 1.5
    m = Maxwell(modulus=G, relaxation_time=LAM)
    wi = np.array([1e-9, 1e-3, 0.1, 0.3, 0.45, 0.499])
    f = ExtensionalFlowCurve(wi / LAM).run(m)
    np.testing.assert_allclose(f.stress[:, 0, 0], G * 2 * wi / (1 - 2 * wi), rtol=1e-12)
    np.testing.assert_allclose(f.stress[:, 1, 1], -G * 2 * wi / (1 + 2 * wi), rtol=1e-12)
    eta = extensional_viscosity(f)
    np.testing.assert_allclose(eta, 4 * G * LAM / (1 - 4 * wi**2), rtol=1e-12)
    assert eta[0] == pytest.approx(4 * G * LAM, rel=1e-15)       # Newtonian: 4 eta_0
    with pytest.raises(ValueError, match=r"rate 0\.25.*divergence"):
        ExtensionalFlowCurve([0.1, 0.25]).run(m)


@given(G=st.floats(0.1, 10), lam=st.floats(0.1, 10), wi=st.floats(1e-3, 3.0))
def test_ucm_startup_closed_form(G, lam, wi):
    """sxx = 2 Wi/(1 - 2 Wi) (1 - exp(-(1 - 2 Wi) t/lam)), syy = -2 Wi/(1 + 2 Wi)
    (1 - exp(-(1 + 2 Wi) t/lam)), Wi = e lam, valid on both sides of Wi = 1/2."""
    m = Maxwell(modulus=G, relaxation_time=lam)
    r = PlanarExtension(rate=wi / lam, strain=10.0, n=101).run(m)
    t = r.time / lam
    k = 1 - 2 * wi
    growth = -np.expm1(-k * t) / k if abs(k) > 1e-12 else t
    sxx = G * 2 * wi * growth
    syy = -G * 2 * wi / (1 + 2 * wi) * -np.expm1(-(1 + 2 * wi) * t)
    rtol = 1e-6 if k > 0 else 1e-5
    np.testing.assert_allclose(r.stress[:, 0, 0], sxx, rtol=rtol, atol=1e-12 * G * wi)
    np.testing.assert_allclose(r.stress[:, 1, 1], syy, rtol=1e-6, atol=1e-12 * G * wi)
    np.testing.assert_allclose(r.shear_stress, 0.0, atol=0)        # pruned: exactly zero
    np.testing.assert_allclose(extensional_viscosity(r), (sxx - syy) * lam / wi,
                               rtol=rtol, atol=1e-12 * G * lam)


def test_unbounded_stretch_raises_naming_protocol_rate_and_time():
    """Past Wi = 1/2 sxx ~ 4/3 exp(1.5 e t) (Wi = 2): it leaves floating point near
    Hencky strain s* = (ln(max float) - ln(4/3)) / 1.5 = 473.0; the error says how far
    the run got instead of returning overflowed numbers."""
    m = Maxwell(relaxation_time=LAM)
    protocol = PlanarExtension(rate=2 / LAM, strain=600.0)
    with pytest.raises(rf.SolverError, match=r"PlanarExtension\(rate=1\.0, ") as info:
        protocol.run(m)
    reached = float(re.search(r"up to time (\S+) ", str(info.value)).group(1))
    s_star = (np.log(np.finfo(float).max) - np.log(4 / 3)) / 1.5
    assert 0.98 * s_star < reached <= s_star        # time = Hencky strain at e = 1
    below = PlanarExtension(rate=1.0, strain=0.9 * s_star, n=3).run(m)   # representable
    assert np.isfinite(below.stress).all() and below.stress[-1, 0, 0] > 1e270


@pytest.mark.parametrize("model", [Maxwell(), TissueModel(p0=4.121)], ids=repr)
def test_huge_hencky_strain_is_not_damped_to_zero(model):
    """A fuzz case: Wi = 1e300 to Hencky strain 1e300 came back finite with sigma = -I
    (c = sigma + I = 0, not positive definite): RODAS5's long steps damped the growing mode
    exp(2 e t) as an L-stable method does.  The step is now bounded to a Hencky strain of
    MAX_STRETCH, so the overflow is met and reported."""
    with pytest.raises(rf.SolverError, match=r"PlanarExtension\(rate=1e\+300, strain=1e\+300"):
        PlanarExtension(rate=1e300, strain=1e300, n=3).run(model)


def test_stretching_flows_bound_the_step():
    """Planar extension at rate e: no step longer than MAX_STRETCH / e, under every solver;
    simple shear is left alone."""
    from rheoframe.solving.integrate import MAX_STRETCH

    assert rf.Flow.planar_extension(-0.3).stretch_rate() == pytest.approx(0.3)
    assert rf.Flow.simple_shear(5.0).stretch_rate() == 0.0
    m = Maxwell(relaxation_time=10.0)                        # Wi = 0.1: a steady state
    r = PlanarExtension(rate=0.01, strain=40.0, n=3).run(m)
    assert r.info["stats"]["steps"] >= 40.0 / MAX_STRETCH
    assert rf.Rosenbrock().bounded(2.0).max_step == 2.0
    assert rf.Scipy().bounded(2.0).bounded(3.0).max_step == 2.0
    assert rf.Odeint(max_step=1.0).bounded(2.0).max_step == 1.0

    class Unbounded(rf.Solver):            # no max_step setting, bounded not overridden
        def solve(self, system, y0, c, s_out, event=None, jumps=None):
            raise AssertionError("not reached")

        def describe(self):
            return {"name": "unbounded"}

    with pytest.raises(TypeError, match="Unbounded cannot bound its step"):
        Unbounded().bounded(1.0)
    with pytest.raises(TypeError, match="Unbounded cannot bound its step"):
        PlanarExtension(rate=0.01, strain=1.0, n=3).run(m, solver=Unbounded())
    for solver in (rf.Scipy(rtol=1e-10), rf.Odeint()):
        np.testing.assert_allclose(PlanarExtension(rate=0.01, strain=40.0, n=3).run(
            m, solver=solver).stress, r.stress, rtol=1e-6, atol=1e-12)


# --- closed forms of the fluidity and tissue models ------------------------------------------

@pytest.mark.parametrize("model", [FluidityMaxwell(beta=3.0, tau0=0.5, modulus=2.0),
                                   TissueModel(p0=3.7), TissueModel(p0=4.2, tau_p=0.5)],
                         ids=repr)
def test_fluidity_closed_forms(model):
    """a = f(2e), sxx = 2e/(a - 2e), syy = -2e/(a + 2e); tissue p the larger root of
    (p - p0)(p - P) = 2 tau_p e; no steady state from e_c = (beta - 1)/tau0 on."""
    critical = (model.beta - 1) / model.tau0
    e = _rates(critical)
    steady = model.steady_states("planar_extension", e)
    assert steady.method == "closed form" and steady.stress.shape == (e.size, 2, 2)
    stress, fields = steady.stress, steady.fields
    a = 2 * model.beta * e / (1 + model.tau0 * e)
    sigma = fields["orientation"]
    np.testing.assert_allclose(fields["fluidity"], a, rtol=1e-14)
    np.testing.assert_allclose(sigma[:, 0, 0], 2 * e / (a - 2 * e), rtol=1e-12)
    np.testing.assert_allclose(sigma[:, 1, 1], -2 * e / (a + 2 * e), rtol=1e-12)
    assert np.all(sigma[:, 0, 1] == 0)
    if isinstance(model, TissueModel):
        p = fields["perimeter"]
        P = model.p0_star + model.alpha * np.sum(sigma**2, axis=(1, 2))
        np.testing.assert_allclose((p - model.p0) * (p - P) / P**2, 2 * model.tau_p * e / P**2,
                                   rtol=1e-7, atol=1e-14)     # round-off of p^2 ~ P^2
        assert np.all(p >= np.maximum(model.p0, P))                   # the larger root
        modulus = model.C * (p - model.p0)
        np.testing.assert_allclose(stress[:, 0, 0] - stress[:, 1, 1],
                                   modulus * (sigma[:, 0, 0] - sigma[:, 1, 1]), rtol=1e-14)
    else:
        np.testing.assert_allclose(stress, model.modulus * sigma, rtol=1e-15)
    for rate in (critical, 3 * critical):
        with pytest.raises(ValueError, match=rf"rate {rate:g}: .*critical rate .* = "
                                             rf"{critical:g}$"):
            model.steady_states("planar_extension", [1e-3, rate])


def test_divergence_edge_cases():
    with pytest.raises(ValueError, match=r"rate 1e-09: .*critical rate .* = 0$"):
        FluidityMaxwell(beta=1.0).steady_states("planar_extension", [1e-9])  # every rate
    stress = FluidityMaxwell(tau0=0.0).steady_states("planar_extension", [1e-3, 1e3]).stress
    np.testing.assert_allclose(stress[:, 0, 0], 1.0, rtol=1e-15)    # b = beta: no e_c
    np.testing.assert_allclose(stress[:, 1, 1], -1 / 3, rtol=1e-15)


@pytest.mark.parametrize(("model", "critical"), MODELS)
def test_closed_form_equals_verified_integration(model, critical):
    rates = _rates(critical)
    exact = ExtensionalFlowCurve(rates).run(model)
    integrated = ExtensionalFlowCurve(rates, options={"method": "integrate"}).run(model)
    assert (exact.info["method"], integrated.info["method"]) == ("closed form", "integration")
    scale = np.abs(exact.stress).max(axis=(1, 2))[:, None, None]    # per rate
    np.testing.assert_allclose(integrated.stress / scale, exact.stress / scale, rtol=1e-9,
                               atol=1e-12)
    for name in exact.fields:
        np.testing.assert_allclose(integrated[name], exact[name], rtol=1e-9, atol=1e-14)


# --- invariants over the whole rate range -------------------------------------------------------

@pytest.mark.parametrize(("model", "critical"), MODELS)
def test_runs_clean_from_1e_9_to_the_divergence(model, critical):
    rates = _rates(critical)
    steady = ExtensionalFlowCurve(rates).run(model)
    _check_invariants(steady, model)
    assert np.all(steady.normal_stress_difference > 0)
    for rate in rates:
        r = PlanarExtension(rate, strain=10.0, n=201).run(model)
        _check_invariants(r, model)
        assert np.all(r.normal_stress_difference[1:] > 0)


@pytest.mark.parametrize(("model", "critical"), MODELS)
def test_startup_reaches_the_steady_state(model, critical):
    """Below the divergence the approach is exponential in Hencky strain; at e <= 0.1 e_c
    Hencky strain 20 leaves a residue below 1e-9 of the steady state."""
    rates = np.array([1e-6, 1e-3, 0.1]) * critical
    steady = ExtensionalFlowCurve(rates).run(model)
    for k, rate in enumerate(rates):
        r = PlanarExtension(rate, strain=20.0, n=11).run(model)
        np.testing.assert_allclose(r.stress[-1], steady.stress[k], rtol=1e-6,
                                   atol=1e-12 * np.abs(steady.stress[k]).max())


# --- Trouton ratios ------------------------------------------------------------------------

def test_maxwell_trouton_ratio():
    """eta_P(e) / eta_S(2e) = 4 / (1 - 4 Wi^2): 4, the Newtonian value, as Wi -> 0."""
    m = Maxwell(modulus=2.0, relaxation_time=LAM)
    wi = np.array([1e-9, 0.1, 0.3, 0.49])
    e = wi / LAM
    tr = (extensional_viscosity(ExtensionalFlowCurve(e).run(m))
          / (rf.protocols.FlowCurve(2 * e).run(m).shear_stress / (2 * e)))
    np.testing.assert_allclose(tr, 4 / (1 - 4 * wi**2), rtol=1e-12)


@pytest.mark.parametrize("model", [FluidityMaxwell(), TissueModel(p0=3.7), TissueModel(p0=4.0)],
                         ids=repr)
def test_fluidity_trouton_ratio(model):
    """At the same invariant rate (gd = 2e) the fluidity is the same, a = f(2e), in both
    flows, so with b = beta/(1 + tau0 e): Tr = eta_P(e)/eta_S(2e) = 4 b^2/(b^2 - 1), times
    q_E/q_S (perimeter excesses in extension and in shear) in the tissue model."""
    e = np.array([1e-9, 1e-3, 0.1, 0.5, 0.9])
    b = 2.0 / (1 + e)
    ext = ExtensionalFlowCurve(e).run(model)
    shear = rf.protocols.FlowCurve(2 * e).run(model)
    tr = extensional_viscosity(ext) / (shear.shear_stress / (2 * e))
    expected = 4 * b**2 / (b**2 - 1)
    if isinstance(model, TissueModel):
        expected *= (ext["perimeter"] - model.p0) / (shear["perimeter"] - model.p0)
        # low-rate limit 16/3 (p0E** - p0)/(p0** - p0), up to O(e / (P - p0)) ~ 1e-8
        p0_2star = 3.85 + 0.36 * (2 / 4 + 4 / 16)                    # 4.12, shear
        p0_ext = 3.85 + 0.36 * 2 * (4 + 1) / (4 - 1) ** 2            # 4.25, extension
        assert tr[0] == pytest.approx(16 / 3 * (p0_ext - model.p0) / (p0_2star - model.p0),
                                      rel=1e-7)
    np.testing.assert_allclose(tr, expected, rtol=1e-12)


# --- the protocol layer ------------------------------------------------------------------------

class SteadyOnly(Material):
    """A material with ``steady_state(flow)`` but no vectorised ``steady_states``."""

    def __init__(self, model):
        self.model = model

    def respond(self, flow, times, **options):
        return self.model.respond(flow, times, **options)

    @property
    def parameters(self):
        return self.model.parameters

    def steady_state(self, flow, **options):
        return self.model.steady_state(flow, **options)


def test_protocol_metadata_round_trip_and_fallback(tmp_path):
    m = Maxwell(relaxation_time=LAM)
    r = PlanarExtension(0.1, strain=2.0, n=5).run(m)
    assert r.info["protocol"]["name"] == "PlanarExtension"
    assert r.flow["kind"] == "planar_extension"
    np.testing.assert_allclose(r.strain, np.linspace(0, 2, 5), rtol=1e-15)   # Hencky
    back = rf.load(r.save(tmp_path / "ext.npz"))
    np.testing.assert_array_equal(extensional_viscosity(back), extensional_viscosity(r))
    rates = [0.01, 0.2]
    direct = ExtensionalFlowCurve(rates).run(m)
    fallback = ExtensionalFlowCurve(rates).run(SteadyOnly(m))
    np.testing.assert_array_equal(fallback.stress, direct.stress)
    assert fallback.info["protocol"]["name"] == "ExtensionalFlowCurve"
    with pytest.raises(ValueError, match="planar_extension result"):
        extensional_viscosity(rf.protocols.FlowCurve([0.1]).run(m))


@pytest.mark.parametrize("kwargs", [{"rate": 0.0}, {"rate": np.nan}, {"strain": -1.0},
                                    {"n": 1}, {"n": 2.5}])
def test_planar_extension_validates(kwargs):
    with pytest.raises(ValueError):
        PlanarExtension(**{"rate": 0.1, "strain": 1.0, **kwargs})


@pytest.mark.parametrize("rates", [[], [0.1, -1.0], [np.inf], [[0.1]]])
def test_flow_curve_validates(rates):
    with pytest.raises(ValueError):
        ExtensionalFlowCurve(rates)
