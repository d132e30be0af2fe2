"""Maxwell/UCM closed forms: startup, N1, steady flow in shear and planar extension."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import rheoframe as rf
from rheoframe.models import Maxwell


@given(G=st.floats(0.1, 10), lam=st.floats(0.1, 10), wi=st.floats(1e-3, 10))
def test_startup_shear_stress_and_n1(G, lam, wi):
    rate = wi / lam
    m = Maxwell(modulus=G, relaxation_time=lam)
    r = rf.protocols.Startup(rate=rate, strain=5 * wi, n=101).run(m)
    t = r.time / lam
    sxy = G * wi * (1 - np.exp(-t))
    n1 = 2 * G * wi**2 * (1 - (1 + t) * np.exp(-t))
    np.testing.assert_allclose(r.shear_stress, sxy, rtol=1e-6, atol=1e-12 * G * wi)
    np.testing.assert_allclose(r.normal_stress_difference, n1, rtol=1e-6,
                               atol=1e-12 * G * wi**2)
    np.testing.assert_allclose(r.stress[:, 1, 1], 0.0, atol=0)   # pruned: exactly zero


def test_event_locates_the_crossing_exactly():
    m = Maxwell(modulus=2.0, relaxation_time=0.5)
    rate, level = 3.0, 1.0          # steady shear stress G lam rate = 3
    r = rf.protocols.Startup(rate=rate, strain=10.0, n=11, threshold=level).run(m)
    t_exact = -0.5 * np.log(1 - level / 3.0)
    assert r.info["events"]["shear_stress"]["strain"] == pytest.approx(rate * t_exact,
                                                                      rel=1e-9)


@pytest.mark.parametrize("kind", ["simple_shear", "planar_extension"])
def test_steady_closed_form_equals_integration(kind):
    m = Maxwell(modulus=1.5, relaxation_time=2.0)
    rates = np.array([1e-3, 0.01, 0.1, 0.2])
    exact = m.steady_states(kind, rates)
    integrated = m.steady_states(kind, rates, method="integrate")
    assert (exact.method, integrated.method) == ("closed form", "integration")
    assert len(integrated.info["strain"]) == rates.size
    np.testing.assert_allclose(integrated.stress, exact.stress, rtol=1e-9, atol=1e-14)
    for name, values in exact.fields.items():
        np.testing.assert_allclose(integrated.fields[name], values, rtol=1e-9, atol=1e-14)


def test_planar_extension_formula_and_divergence():
    lam = 2.0
    m = Maxwell(relaxation_time=lam)
    e = np.array([0.01, 0.1, 0.2, 0.24])
    stress = m.steady_states("planar_extension", e).stress
    np.testing.assert_allclose(stress[:, 0, 0], 2 * e * lam / (1 - 2 * e * lam), rtol=1e-12)
    np.testing.assert_allclose(stress[:, 1, 1], -2 * e * lam / (1 + 2 * e * lam), rtol=1e-12)
    with pytest.raises(ValueError, match="divergence"):
        m.steady_states("planar_extension", [0.25])


def test_shear_flow_curve():
    m = Maxwell(modulus=3.0, relaxation_time=0.5)
    rates = np.logspace(-3, 1, 9)
    f = rf.protocols.FlowCurve(rates).run(m)
    np.testing.assert_allclose(f.shear_stress, 3.0 * 0.5 * rates, rtol=1e-13)
    np.testing.assert_allclose(f.normal_stress_difference, 2 * 3.0 * (0.5 * rates) ** 2,
                               rtol=1e-12)


@pytest.mark.parametrize("solver", [rf.Rosenbrock(), rf.Scipy()], ids=["RODAS5", "Radau"])
def test_terminal_event_stops_the_integration(solver):
    m = Maxwell(modulus=2.0, relaxation_time=0.5)
    full = rf.protocols.Startup(3.0, 10.0, n=11, threshold=1.0).run(m, solver=solver)
    stop = rf.protocols.Startup(3.0, 10.0, n=11, threshold=1.0,
                                stop_at_threshold=True).run(m, solver=solver)
    located = stop.info["events"]["shear_stress"]["strain"]
    assert located == pytest.approx(full.info["events"]["shear_stress"]["strain"], rel=1e-9)
    assert np.all(np.isnan(stop.shear_stress[stop.strain > located]))
    assert stop.info["stats"]["rhs_evaluations"] < full.info["stats"]["rhs_evaluations"]
