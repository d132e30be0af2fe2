"""Cessation of shear: relaxation closed forms after steady and transient shear.

With no flow every model's orientation obeys ``d sigma/dt = -a sigma`` with the fluidity
frozen (strain-driven) or ``a = 1/lambda`` (Maxwell): each component decays as
``exp(-a t)``.  Tolerances: RODAS5 at rtol 1e-10 on these contracting relaxations has a global
error within the sum of its local tolerances,
``steps * (rtol |y| + atol + rtol scale_floor max|y|)`` (:func:`close`).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rheoframe as rf
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel

TIGHT = rf.Rosenbrock(rtol=1e-10)
MODELS = [Maxwell(), FluidityMaxwell(), TissueModel(p0=3.7), TissueModel(p0=4.0)]
IDS = ["Maxwell", "FluidityMaxwell", "Tissue3.7", "Tissue4.0"]


def close(actual, desired, r) -> None:
    """``actual == desired`` within the sum of the local error tolerances of run ``r``."""
    steps = r.info["stats"]["steps"]
    floor = TIGHT.atol + TIGHT.rtol * TIGHT.scale_floor * np.abs(desired).max()
    np.testing.assert_allclose(actual, desired, rtol=steps * TIGHT.rtol, atol=steps * floor)


@pytest.mark.parametrize("G, lam, gd", [(1.0, 1.0, 1e-3), (2.0, 0.5, 0.7), (0.5, 2.0, 3.0)])
def test_maxwell_after_steady_shear(G, lam, gd):
    """Steady UCM: Sxy = G lam gd, N1 = 2 G (lam gd)^2; with L = 0 every component of sigma
    decays as exp(-t/lam), so N1(t) = 2 G (lam gd)^2 exp(-t/lam) (not exp(-2t/lam))."""
    m = Maxwell(modulus=G, relaxation_time=lam)
    r = rf.protocols.Cessation(gd, None, duration=10 * lam, n=81).run(m, solver=TIGHT)
    decay = np.exp(-r.time / lam)
    close(r.shear_stress, G * lam * gd * decay, r)
    close(r.normal_stress_difference, 2 * G * (lam * gd) ** 2 * decay, r)
    before = r.info["before_stop"]
    assert before["method"] == "closed form" and before["strain"] is None
    assert before["stress"][0][1] == pytest.approx(G * lam * gd, rel=1e-14)
    assert r.time[0] == 0.0 and np.all(r.strain == 0.0)


def test_maxwell_after_transient_shear():
    """Stopped at strain s (Wi = lam gd): Sxy = G Wi (1 - e^{-s/Wi}), then e^{-t/lam}."""
    G, lam, gd, s = 1.5, 2.0, 0.4, 0.6
    m = Maxwell(modulus=G, relaxation_time=lam)
    r = rf.protocols.Cessation(gd, s, duration=20.0, n=41).run(m, solver=TIGHT)
    wi = lam * gd
    at_stop = G * wi * (1 - np.exp(-s / wi))
    assert r.info["before_stop"]["stress"][0][1] == pytest.approx(at_stop, rel=1e-8)
    close(r.shear_stress, r.info["before_stop"]["stress"][0][1] * np.exp(-r.time / lam), r)


@pytest.mark.parametrize("p0", [3.7, 4.0])
@pytest.mark.parametrize("gd", [1e-4, 0.1, 5.0])
def test_tissue_after_steady_shear(p0, gd):
    """Fluidity frozen at f(gd), sigma = sigma_ss e^{-a t}; p solves the scalar ODE
    dp/dt = -(p - p0)(p - P(t))/tau_p, P(t) = p0* + alpha |sigma_ss|^2 e^{-2 a t}, and the
    stress C (p - p0) dev(sigma) relaxes to the zero-shear state."""
    m = TissueModel(p0=p0)
    a = m.beta * gd / (1 + m.tau0 * gd / 2)
    duration = 40 / a                                     # e^{-40}: relaxed
    r = rf.protocols.Cessation(gd, None, duration=duration, n=81).run(m, solver=TIGHT)
    steady = m.steady_state(rf.Flow.simple_shear(gd))
    sigma = steady.fields["orientation"]
    np.testing.assert_allclose(r["fluidity"], a, rtol=1e-15)          # frozen (ulps)
    close(r["orientation"], sigma * np.exp(-a * r.time)[:, None, None], r)

    def dq(t, q):               # q = p - p0, integrated as such: no cancellation near p0
        P = m.p0_star + m.alpha * np.sum(sigma**2) * np.exp(-2 * a * t)
        return -q * (q + m.p0 - P) / m.tau_p

    q0 = float(steady.fields["perimeter"]) - m.p0
    qref = solve_ivp(dq, (0, duration), [q0], method="Radau", t_eval=r.time, rtol=1e-12,
                     atol=1e-30).y[0]
    ref = m.p0 + qref
    close(r["perimeter"], ref, r)
    dev = sigma - 0.5 * np.trace(sigma) * np.eye(2)
    stress = m.C * qref[:, None, None] * dev * np.exp(-a * r.time)[:, None, None]
    close(r.stress, stress, r)
    rest = m.rest_state()["perimeter"]
    assert r["perimeter"][-1] == pytest.approx(rest, abs=1e-9)       # zero-shear state
    assert np.abs(r.stress[-1]).max() < 1e-15 * np.abs(r.stress[0]).max() + 1e-17


def test_tissue_after_transient_shear_continues_the_startup():
    m = TissueModel(p0=3.7)
    gd, s = 0.01, 2.0
    start = rf.protocols.Startup(gd, s, n=2).run(m)
    r = rf.protocols.Cessation(gd, s, duration=10.0, n=21).run(m)
    before = r.info["before_stop"]
    assert before["method"] == "startup" and before["strain"] == s
    np.testing.assert_array_equal(before["stress"], start.stress[-1])
    for name in start.fields:
        np.testing.assert_array_equal(before["fields"][name], start[name][-1])
        np.testing.assert_array_equal(r[name][0], start[name][-1])


def test_fluidity_maxwell_after_steady_shear():
    m = FluidityMaxwell(modulus=2.0)
    gd = 0.3
    r = rf.protocols.Cessation(gd, np.inf, duration=50.0, n=41).run(m, solver=TIGHT)
    a = m.beta * gd / (1 + m.tau0 * gd / 2)
    close(r.shear_stress, 2.0 * gd / a * np.exp(-a * r.time), r)      # Sxy_ss = G gd / a


def test_solver_failure_names_the_protocol():
    c = rf.protocols.Cessation(0.1, None, 10.0)
    with pytest.raises(rf.SolverError, match=r"Cessation\(rate=0.1.*rate 0.*clock"):
        c.run(TissueModel(p0=3.7), solver=rf.Rosenbrock(max_steps=2))


def test_round_trip(tmp_path):
    r = rf.protocols.Cessation(0.1, 1.0, 10.0, n=11).run(TissueModel(p0=4.0))
    again = rf.load(r.save(tmp_path / "cessation.npz"))
    assert again.info["before_stop"] == r.info["before_stop"]
    np.testing.assert_array_equal(again.stress, r.stress)


@pytest.mark.parametrize("kwargs, name", [
    ({"rate": 0.0}, "rate"), ({"rate": -1.0}, "rate"), ({"rate": np.inf}, "rate"),
    ({"strain_before": 0.0}, "strain_before"), ({"strain_before": np.nan}, "strain_before"),
    ({"duration": -1.0}, "duration"), ({"n": 1}, "n"), ({"spacing": "geometric"}, "spacing")])
def test_invalid_arguments(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        rf.protocols.Cessation(**{"rate": 0.1, "strain_before": 1.0, "duration": 1.0,
                                  **kwargs})


@pytest.mark.parametrize("m", MODELS, ids=IDS)
@pytest.mark.parametrize("rate", [1e-9, 1e-3, 1.0, 1e3])
@pytest.mark.parametrize("strain_before", [1e-4, 10.0, None])
def test_runs_clean(m, rate, strain_before):
    """No NaN, q >= 0, sigma + I positive definite, over rates 1e-9..1e3."""
    r = rf.protocols.Cessation(rate, strain_before, duration=100.0, n=41).run(m)
    assert np.all(np.isfinite(r.stress))
    c = r["orientation"] + np.eye(2)
    assert np.all(c[:, 0, 0] + c[:, 1, 1] > 0)
    assert np.all(c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2 > 0)
    if "perimeter" in r:
        assert np.all(r["perimeter"] - m.p0 >= 0)
    if "fluidity" in r:
        assert np.all(r["fluidity"] >= 0)
