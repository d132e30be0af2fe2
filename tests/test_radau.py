"""The compiled Radau IIA (order 5) solver: coefficients, orders, stiff accuracy, contract.

Kernel tests integrate problems in autonomous form (time is ``y[1]``, ``y[1]' = 1``) by
:func:`rheoframe.solvers.radau.integrate` at fixed steps (``first_step = max_step = h``,
an absolute error scale no step fails, a Newton tolerance far below the errors measured).
Orders are slopes of ``log(error)`` against ``log(h)`` over halvings of ``h``.  The solver
tests go through the public API against closed forms (Maxwell) and against the compiled
Rosenbrock at tight tolerances on the tissue model.
"""

import numpy as np
import pytest
from numba import njit
from scipy.integrate._ivp import radau as scipy_radau

import rheoframe as rf
from rheoframe.models import Maxwell, TissueModel
from rheoframe.solvers import STATISTICS, Radau, SolverError, radau
from rheoframe.solvers.rosenbrock import Controller, Tolerances


@njit
def _linear_rhs(y, c, out):
    """``x' = -x + 2 v``, ``v' = -2 x - v``: ``x = exp(-t) cos 2t``, ``v = -exp(-t) sin 2t``."""
    out[0] = -y[0] + 2.0 * y[1]
    out[1] = -2.0 * y[0] - y[1]


@njit
def _linear_jacobian(y, c, out):
    out[0, 0] = -1.0
    out[0, 1] = 2.0
    out[1, 0] = -2.0
    out[1, 1] = -1.0


@njit
def _pr_rhs(y, c, out):
    """Prothero-Robinson ``x' = -lambda (x - sin t) + cos t``, solution ``sin t``."""
    out[0] = -c[0] * (y[0] - np.sin(y[1])) + np.cos(y[1])
    out[1] = 1.0


@njit
def _pr_jacobian(y, c, out):
    out[0, 0] = -c[0]
    out[0, 1] = c[0] * np.cos(y[1]) - np.sin(y[1])
    out[1, 0] = 0.0
    out[1, 1] = 0.0


@njit
def _no_event(y, c):
    return y[0]


@njit
def _run_linear(tolerances, controller, newton, y0, c, s_out, Y, stats, result):
    return radau.integrate(_linear_rhs, _linear_jacobian, _no_event, Tolerances(*tolerances),
                           Controller(*controller), radau.Newton(*newton), y0, c, s_out,
                           np.full(2, -np.inf), np.zeros(0), 0, 0.0, Y, stats, result, y0.size)


@njit
def _run_pr(tolerances, controller, newton, y0, c, s_out, Y, stats, result):
    return radau.integrate(_pr_rhs, _pr_jacobian, _no_event, Tolerances(*tolerances),
                           Controller(*controller), radau.Newton(*newton), y0, c, s_out,
                           np.full(2, -np.inf), np.zeros(0), 0, 0.0, Y, stats, result, y0.size)


def _fixed(run, h, y0, c, s_out):
    """States at ``s_out`` with fixed steps ``h`` (every step accepted)."""
    Y = np.empty((s_out.size, 2))
    stats = np.zeros(5, dtype=np.int64)
    status = run((0.0, np.full(2, 1e-2), 0.0), tuple(Controller(h, h, 10**7)),
                 tuple(radau.Newton(1e-12)), y0, c, s_out, Y, stats, np.zeros(2))
    assert status == 0 and stats[1] == 0
    return Y


def _orders(hs, errors):
    return np.diff(np.log(errors)) / np.diff(np.log(hs))


def test_coefficients_are_radau_iia_of_order_5():
    """The quadrature ``b = A[-1]`` at the nodes integrates ``t**k``, k < 5, exactly (order 5;
    Radau: ``c_3 = 1``); the stage conditions ``sum_j a_ij c_j**(k-1) = c_i**k / k``, k <= 3
    (stage order 3); the transformation block-diagonalises ``A^-1`` into scipy's independently
    written eigenvalues ``3 + 3**(2/3) - 3**(1/3)`` and its complex pair.
    """
    c, A = radau.NODES, radau.A
    for k in range(1, 6):
        assert A[-1] @ c ** (k - 1) == pytest.approx(1.0 / k, abs=1e-15)
    for k in range(1, 4):
        np.testing.assert_allclose(A @ c ** (k - 1), c ** k / k, atol=1e-15)
    np.testing.assert_allclose(radau.TI @ np.linalg.inv(A) @ radau.T, radau.LAMBDA, atol=1e-12)
    assert radau.GAMMA == pytest.approx(scipy_radau.MU_REAL, rel=1e-14)
    assert complex(radau.ALPHA, -radau.BETA) == pytest.approx(scipy_radau.MU_COMPLEX, rel=1e-14)


def test_the_dense_coefficients_give_the_collocation_polynomial():
    """Rosenbrock's continuous extension with ``d = DENSE z`` passes through ``y0`` at 0 and
    ``y0 + z_i`` at the nodes ``c_i`` (a cubic through four points: the collocation
    polynomial), for random ``z``."""
    rng = np.random.default_rng(1)
    y0, z = rng.normal(size=3), rng.normal(size=(3, 3))
    d = radau.DENSE @ z
    y1 = y0 + z[2]
    for theta, want in zip(np.r_[0.0, radau.NODES], [y0, *(y0 + z)], strict=True):
        t1 = 1.0 - theta
        got = t1 * y0 + theta * (y1 + t1 * (d[0] + theta * (d[1] + theta * d[2])))
        np.testing.assert_allclose(got, want, atol=1e-13)


def test_fifth_order_on_a_linear_problem():
    """Error at t = 2 for h = 0.2, 0.1, 0.05: each halving gains 2**5."""
    hs = np.array([0.2, 0.1, 0.05])
    exact = np.exp(-2.0) * np.array([np.cos(4.0), -np.sin(4.0)])
    errors = [np.abs(_fixed(_run_linear, h, np.array([1.0, 0.0]), np.zeros(1),
                            np.array([0.0, 2.0]))[-1] - exact).max() for h in hs]
    orders = _orders(hs, errors)
    assert np.all((4.7 < orders) & (orders < 5.4)), orders


def test_dense_output_is_of_order_3():
    """One step from the exact value: the collocation polynomial's worst error at theta =
    0.2 .. 0.8 is O(h**4) (dense output of order 3), the step's end point O(h**6)."""
    hs = np.array([0.1, 0.05])
    theta = np.array([0.2, 0.4, 0.6, 0.8])
    errors = []
    for h in hs:
        t = theta * h
        Y = _fixed(_run_linear, h, np.array([1.0, 0.0]), np.zeros(1), np.r_[0.0, t, h])
        errors.append(np.abs(Y[1:-1, 0] - np.exp(-t) * np.cos(2 * t)).max())
    assert abs(_orders(hs, errors)[0] - 4.0) < 0.35


def _prothero_robinson(hs, lam=1e6):
    """Largest errors at the step points and at the mid-step (dense) outputs over [0, 1]."""
    at_steps, dense = [], []
    for h in hs:
        n = round(1.0 / h)
        s_out = np.sort(np.r_[np.linspace(0.0, 1.0, n + 1), (np.arange(n) + 0.5) * h])
        Y = _fixed(_run_pr, h, np.zeros(2), np.array([lam]), s_out)
        error = np.abs(Y[:, 0] - np.sin(s_out))
        at_steps.append(error[::2].max())
        dense.append(error[1::2].max())
    return np.array(at_steps), np.array(dense)


def test_no_order_loss_on_a_stiff_prothero_robinson_component():
    """``lambda h = 1e5 .. 1.25e4``: in the stiff limit the error at the steps is
    ``O(h**q / lambda)`` with the stage order ``q = 3`` (Hairer & Wanner II, Sec. IV.15):
    it falls like h**3 (measured 2.98-3.01; RODAS5 falls like h**0.9 here) from 1e-11 at
    ``h = 0.1``, and a hundred times stiffer problem has a hundred times smaller error
    (measured 100.2, 104.2 at ``h = 0.1, 0.05``: the
    stiff component is followed ever more closely, no order is lost to the stiffness).  The
    dense output keeps its nonstiff order 3 (errors falling like h**4: 3.97-3.99).
    """
    hs = np.array([0.1, 0.05, 0.025, 0.0125])
    at_steps, dense = _prothero_robinson(hs)
    stiffer, _ = _prothero_robinson(hs[:2], lam=1e8)    # then round-off: 1e-16
    assert np.all((2.7 < _orders(hs, at_steps)) & (_orders(hs, at_steps) < 3.3))
    assert np.all(at_steps < 2e-11)
    np.testing.assert_allclose(at_steps[:2] / stiffer, 100.0, rtol=0.1)
    assert np.all(_orders(hs, dense) > 3.8)


G, LAM, RATE = 2.0, 0.5, 3.0
MAXWELL = Maxwell(modulus=G, relaxation_time=LAM)


def test_maxwell_startup_and_the_contract():
    """Closed form ``S_xy = G lam gd (1 - exp(-t/lam))``; the :data:`STATISTICS` keys, with
    the Jacobian and the LUs reused across steps (fewer of them than steps)."""
    r = MAXWELL.respond(rf.Flow.simple_shear(RATE), np.linspace(0.0, 3.0, 31),
                        solver=Radau(rtol=1e-9))
    exact = G * LAM * RATE * (1 - np.exp(-r.time / LAM))
    np.testing.assert_allclose(r.shear_stress, exact, rtol=1e-8, atol=1e-14)
    stats = r.info["stats"]
    assert tuple(stats) == STATISTICS and all(isinstance(v, int) for v in stats.values())
    assert stats["jacobian_evaluations"] < stats["steps"]
    assert stats["lu_decompositions"] <= stats["steps"] + stats["rejected"]
    assert r.info["solver"]["name"] == "RADAU5"


def test_error_falls_with_rtol():
    """Maxwell startup against its closed form: each two decades of ``rtol`` cut the error
    by more than a decade."""
    times = np.linspace(0.0, 3.0, 31)
    exact = G * LAM * RATE * (1 - np.exp(-times / LAM))
    errors = [np.abs(MAXWELL.respond(rf.Flow.simple_shear(RATE), times,
                                     solver=Radau(rtol=rtol)).shear_stress - exact).max()
              for rtol in (1e-4, 1e-6, 1e-8, 1e-10)]
    assert np.all(np.diff(np.log10(errors)) < -1.0), errors


def test_events_in_the_kernel_and_by_root_finding():
    """The upward shear-stress crossing (located in the kernel) and a general, terminal one
    (root finding on re-integrations) against the closed form's crossing time."""
    level = 0.5 * G * LAM * RATE
    exact = -LAM * np.log(1 - level / (G * LAM * RATE))
    times = np.linspace(0.0, 3.0, 7)
    native = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=Radau(rtol=1e-10),
                             events={"shear_stress": level})
    assert native.info["events"]["shear_stress"]["time"] == pytest.approx(exact, rel=1e-8)
    general = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=Radau(rtol=1e-10),
                              events=[rf.Crossing(lambda s, S: S[0, 1], level, terminal=True,
                                                  name="stop")])
    assert general.info["events"]["stop"]["time"] == pytest.approx(exact, rel=1e-8)
    assert np.all(np.isnan(general.shear_stress[times > exact]))
    assert np.all(np.isfinite(general.shear_stress[times <= exact]))


def _relative(a, b):
    keep = np.abs(b) > 1e-8 * np.abs(b).max()
    return np.max(np.abs(a[keep] - b[keep]) / np.abs(b[keep]))


def test_agrees_with_rosenbrock_on_a_tissue_startup():
    """``gd = 1e-3, p0 = 3.6`` to strain 10 at rtol = 1e-10: Radau and RODAS5P (each about
    1e-10 from the reference) agree pointwise to 1e-8."""
    protocol = rf.protocols.Startup(1e-3, 10.0, n=201)
    model = TissueModel(p0=3.6)
    a = protocol.run(model, solver=Radau(rtol=1e-10, atol=1e-14))
    b = protocol.run(model, solver=rf.Rosenbrock("RODAS5P", rtol=1e-10, atol=1e-14))
    assert _relative(a.shear_stress, b.shear_stress) < 1e-8


def test_lands_on_the_kinks_of_an_oscillation():
    """Large-amplitude oscillation from rest (``|gd|`` has kinks at the zeros of ``cos t``):
    Radau, landing on each, agrees with RODAS5P to 1e-8 of the amplitude at rtol = 1e-10."""
    model = TissueModel(p0=3.7)
    flow = rf.Flow.oscillatory_shear(1.0, 1.0)
    times = np.linspace(0.0, 4 * np.pi, 401)
    a = model.respond(flow, times, solver=Radau(rtol=1e-10, atol=1e-14))
    b = model.respond(flow, times, solver=rf.Rosenbrock("RODAS5P", rtol=1e-10, atol=1e-14))
    scale = np.abs(b.shear_stress).max()
    assert np.abs(a.shear_stress - b.shear_stress).max() < 1e-8 * scale


def test_bad_settings_name_the_parameter():
    with pytest.raises(ValueError, match="rtol"):
        Radau(rtol=2.0)
    with pytest.raises(ValueError, match="atol"):
        Radau(atol=-1.0)
    with pytest.raises(ValueError, match="scale_floor"):
        Radau(scale_floor=1.5)
    with pytest.raises(ValueError, match="max_steps"):
        Radau(max_steps=0)
    with pytest.raises(ValueError, match="max_step"):
        Radau(max_step=0.0)
    with pytest.raises(SolverError, match="maximum number of steps"):
        MAXWELL.respond(rf.Flow.simple_shear(RATE), [0.0, 3.0],
                        solver=Radau(rtol=1e-10, max_steps=3))


@pytest.mark.parametrize("rtol,smooth", [(1e-5, "RODAS5"), (1e-7, "RODAS5"),
                                          (1e-10, "RADAU5")])
def test_auto_runs_the_method_its_tolerance_and_problem_select(rtol, smooth):
    """``Auto`` gives exactly the selected method's answer: Radau only at tight tolerances
    and without kinks (oscillation: DOP853, non-stiff here)."""
    auto = rf.solvers.Auto(rtol=rtol, atol=1e-14)
    assert auto.describe() == {"name": "auto", "rtol": rtol, "atol": 1e-14, "smooth": smooth,
                               "kinks": "DOP853", "kinks_if_stiff": "RODAS5"}
    assert auto.choose().describe()["name"] == smooth and auto.choose().rtol == rtol
    times = np.linspace(0.0, 3.0, 31)
    a = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=auto)
    b = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=auto.choose())
    np.testing.assert_array_equal(a.shear_stress, b.shear_stress)
    assert a.info["stats"] == b.info["stats"]
    flow, times = rf.Flow.oscillatory_shear(0.1, 1.0), np.linspace(0.0, 4.0, 9)
    a = MAXWELL.respond(flow, times, solver=auto)
    assert auto.choose([0.0]).rtol == rf.solvers.DOP853_RTOL * rtol
    b = MAXWELL.respond(flow, times, solver=rf.DOP853(rtol=rf.solvers.DOP853_RTOL * rtol,
                                                      atol=1e-14))
    np.testing.assert_array_equal(a.shear_stress, b.shear_stress)
    assert a.info["stats"] == b.info["stats"]


def test_auto_bounds_its_step_and_checks_its_settings():
    bounded = rf.solvers.Auto(rtol=1e-10).bounded(2.0)
    assert bounded.max_step == 2.0 and bounded.choose().max_step == 2.0
    with pytest.raises(ValueError, match="rtol"):
        rf.solvers.Auto(rtol=2.0)
    with pytest.raises(ValueError, match="atol"):
        rf.solvers.Auto(atol={"perimeter": -1.0})
