"""The Rosenbrock tableaus through the compiled kernel: coefficients, orders, dense output.

Each problem is written in autonomous form (the time is the unknown ``y[1]``, ``y[1]' =
1``), as the generated systems are, and integrated by :func:`integrate` at fixed steps
(``first_step = max_step = h`` with a tolerance no step fails).  Orders are slopes of
``log(error)`` against ``log(h)`` over halvings of ``h``; a wrong coefficient drops an
order to 1 or 2.
"""

import numpy as np
import pytest
from numba import njit

from rheoframe.solvers.rosenbrock import (
    METHODS,
    RODAS5P,
    Controller,
    Tableau,
    Tolerances,
    integrate,
)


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
def _smooth_rhs(y, c, out):
    """``x' = cos(t) x`` (non-stiff), solution ``exp(sin t)``."""
    out[0] = np.cos(y[1]) * y[0]
    out[1] = 1.0


@njit
def _smooth_jacobian(y, c, out):
    out[0, 0] = np.cos(y[1])
    out[0, 1] = -np.sin(y[1]) * y[0]
    out[1, 0] = 0.0
    out[1, 1] = 0.0


@njit
def _no_event(y, c):
    return y[0]


@njit
def _run_pr(tableau, tolerances, controller, y0, c, s_out, Y, stats, result):
    return integrate(_pr_rhs, _pr_jacobian, _no_event, Tableau(*tableau),
                     Tolerances(*tolerances), Controller(*controller), y0, c, s_out,
                     np.full(2, -np.inf), np.zeros(0), 0, 0.0, Y, stats, result, y0.size)


@njit
def _run_smooth(tableau, tolerances, controller, y0, c, s_out, Y, stats, result):
    return integrate(_smooth_rhs, _smooth_jacobian, _no_event, Tableau(*tableau),
                     Tolerances(*tolerances), Controller(*controller), y0, c, s_out,
                     np.full(2, -np.inf), np.zeros(0), 0, 0.0, Y, stats, result, y0.size)


def _fixed(run, method, h, y0, c, s_out):
    """States at ``s_out`` with fixed steps ``h`` (every step accepted)."""
    Y = np.empty((s_out.size, 2))
    stats = np.zeros(4, dtype=np.int64)
    status = run(tuple(METHODS[method]), (0.5, np.full(2, 1e3), 0.0),
                 tuple(Controller(h, h, 10**7)), y0, c, s_out, Y, stats, np.zeros(2))
    assert status == 0 and stats[1] == 0
    return Y


def _orders(hs, errors):
    return np.diff(np.log(errors)) / np.diff(np.log(hs))


def test_rodas5p_coefficients_match_the_published_nodes():
    """``c_i = sum_j alpha_ij`` and ``d_i = sum_j gamma_ij`` (diagonal included;
    OrdinaryDiffEq.jl's
    ``RODAS5Pc``, ``RODAS5Pd``, published separately from ``A`` and ``C``) follow from the
    transcribed ``A``, ``C`` and ``gamma`` through ``Gamma = (I / gamma - C)^-1``,
    ``alpha = A Gamma``: a mistyped digit shows here at ~1e-3 or worse.
    """
    gamma_matrix = np.linalg.inv(np.eye(8) / RODAS5P.gamma - RODAS5P.C)
    c = [0.0, 0.6358126895828704, 0.4095798393397535, 0.9769306725060716,
         0.4288403609558664, 1.0, 1.0, 1.0]
    d = [0.21193756319429014, -0.42387512638858027, -0.3384627126235924,
         1.8046452872882734, 2.325825639765069, 0.0, 0.0, 0.0]
    np.testing.assert_allclose((RODAS5P.A @ gamma_matrix).sum(axis=1), c, atol=1e-13)
    np.testing.assert_allclose(gamma_matrix.sum(axis=1), d, atol=1e-13)


@pytest.mark.parametrize("method", ["RODAS5", "RODAS5P"])
def test_fifth_order_on_a_smooth_problem(method):
    """Error at t = 2 for h = 0.1, 0.05, 0.025: each halving gains 2**5 (measured orders
    5.02-5.06; a wrong coefficient gives 1-4)."""
    hs = np.array([0.1, 0.05, 0.025])
    errors = [abs(_fixed(_run_smooth, method, h, np.array([1.0, 0.0]), np.zeros(1),
                         np.array([0.0, 2.0]))[-1, 0] - np.exp(np.sin(2.0))) for h in hs]
    assert np.all((4.7 < _orders(hs, errors)) & (_orders(hs, errors) < 5.4))


@pytest.mark.parametrize("method,dense_order", [("RODAS4", 3), ("RODAS5", 4), ("RODAS5P", 4)])
def test_dense_output_order(method, dense_order):
    """One step from the exact value: the continuous extension's worst error at theta =
    0.2, 0.4, 0.6, 0.8 is O(h**(q + 1)) for a dense output of order q (measured on the last
    halving, h = 0.1 -> 0.05: 4.08, 5.10, 4.93; the step's own end point is O(h**(p + 1)),
    so it cannot hide a lower dense order)."""
    hs = np.array([0.1, 0.05])
    theta = np.array([0.2, 0.4, 0.6, 0.8])
    errors = []
    for h in hs:
        Y = _fixed(_run_smooth, method, h, np.array([1.0, 0.0]), np.zeros(1),
                   np.r_[0.0, theta * h, h])
        errors.append(np.abs(Y[1:-1, 0] - np.exp(np.sin(theta * h))).max())
    assert abs(_orders(hs, errors)[0] - (dense_order + 1)) < 0.35


def _prothero_robinson(method, hs, lam=1e6):
    """Largest errors at the step points and at the mid-step (dense) outputs over [0, 1]."""
    at_steps, dense = [], []
    for h in hs:
        n = round(1.0 / h)
        s_out = np.sort(np.r_[np.linspace(0.0, 1.0, n + 1), (np.arange(n) + 0.5) * h])
        Y = _fixed(_run_pr, method, h, np.zeros(2), np.array([lam]), s_out)
        error = np.abs(Y[:, 0] - np.sin(s_out))
        at_steps.append(error[::2].max())
        dense.append(error[1::2].max())
    return np.array(at_steps), np.array(dense)


def test_rodas5p_keeps_its_order_on_a_stiff_prothero_robinson_component():
    """``lambda = 1e6``, ``lambda h = 1e5 .. 1.25e4``: RODAS5's error falls like h**0.8-0.9
    (the order reduction ``docs/peers.md`` measures on the tissue model's perimeter),
    RODAS5P's like h**3 at the steps (measured 2.98, 3.03; errors 5e-12 .. 8e-14, far above
    round-off) and like h**4 in its dense output (3.98, 3.99, 4.00), where RODAS5's falls
    from 3.9 to 2.5.
    """
    hs = np.array([0.1, 0.05, 0.025])
    steps5, _ = _prothero_robinson("RODAS5", hs)
    steps5p, _ = _prothero_robinson("RODAS5P", hs)
    assert np.all(_orders(hs, steps5) < 1.2)
    assert np.all(_orders(hs, steps5p) > 2.7)
    assert np.all(steps5p < steps5 / 30)
    hs = np.array([0.1, 0.05, 0.025, 0.0125])
    _, dense5p = _prothero_robinson("RODAS5P", hs)
    assert np.all(_orders(hs, dense5p) > 3.8)


def test_the_solver_knows_every_tableau_by_name():
    """Making a solver imports no numba, so the names are listed twice: they must agree."""
    from rheoframe.solvers import ROSENBROCK_METHODS
    from rheoframe.solvers.rosenbrock import METHODS

    assert ROSENBROCK_METHODS == tuple(METHODS)
