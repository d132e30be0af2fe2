"""Compiled Radau IIA of order 5 in the design of Hairer & Wanner's RADAU5.

Hairer & Wanner, *Solving ODEs II*, 2nd ed., Sec. IV.8, and their Fortran ``radau5.f``:
the three-stage collocation method at the Radau points ``c = ((4 - sqrt 6)/10, (4 +
sqrt 6)/10, 1)`` (order 5, stage order 3, L-stable, stiffly accurate: no order reduction
on stiff components of Prothero-Robinson type beyond the stage order).  Per step:

* the stage increments ``Z = (z_1, z_2, z_3)`` solve ``Z = h (A x I) F(y + Z)`` by
  simplified Newton, in the variables ``W = (T^-1 x I) Z`` that split the ``3m x 3m``
  iteration matrix into one real ``(gamma/h I - J)`` and one complex ``((alpha + i
  beta)/h I - J)`` system of size ``m`` (``T^-1 A^-1 T`` = :data:`LAMBDA`);
* the Jacobian ``J`` and both LU factorisations are kept across steps while Newton
  converges fast (rate ``theta <= Newton.reuse_rate``) and the step size changes by a
  ratio inside ``[keep_low, keep_high]``; a slow or diverging iteration shortens the step
  and takes a fresh Jacobian;
* the starting values extrapolate the previous step's collocation polynomial;
* the error estimate is the embedded order-3 one of ``radau5.f`` (``ESTRAD``), filtered
  through ``(gamma/h I - J)^-1`` and refined once by one more right-hand side after a
  rejection or on the first step;
* the step-size control is Gustafsson's predictive controller, with a safety factor that
  falls with the number of Newton iterations;
* the dense output is the collocation polynomial (order 3, exact at the step ends),
  written in the continuous-extension form of :mod:`~rheoframe.solvers.rosenbrock`
  (``(1 - t) y0 + t (y1 + (1 - t)(d_0 + t (d_1 + t d_2)))``, :data:`DENSE`), so that
  Rosenbrock's :func:`~rheoframe.solvers.rosenbrock.dense` and
  :func:`~rheoframe.solvers.rosenbrock.event_location` serve both.

The landing on kinks, the error norm (the ``scale_floor`` measure), the first step, the
LU factorisation and solve (real and complex) are Rosenbrock's compiled helpers.  As
there, :func:`integrate` takes the model's functions as arguments, is inlined, and
:func:`kernel_source` is the ``radau(...)`` each generated module compiles with its own
``rhs``, ``jacobian`` and ``shear_stress`` (:mod:`rheoframe.constitutive.codegen`).

Unlike ``radau5.f``, ``rtol`` is not rescaled internally: the error estimate is measured
against ``atol + rtol * scale`` exactly as Rosenbrock's, so the same tolerances give the
same error measure (and a smaller actual error: the estimate is of order 3).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from rheoframe.solvers.rosenbrock import (
    EPS,
    _lu,
    _solve,
    dense,
    dense_coefficients,
    error_norm,
    event_location,
    initial_step,
    land,
)

__all__ = ["Newton", "NODES", "A", "T", "TI", "LAMBDA", "DENSE", "integrate", "kernel_source",
           "newton_tolerance"]

_S6 = np.sqrt(6.0)
#: Radau IIA nodes.
NODES = np.array([(4.0 - _S6) / 10.0, (4.0 + _S6) / 10.0, 1.0])
#: Radau IIA coefficients (Hairer & Wanner II, Table IV.5.6).
A = np.array([[(88.0 - 7.0 * _S6) / 360.0, (296.0 - 169.0 * _S6) / 1800.0,
               (-2.0 + 3.0 * _S6) / 225.0],
              [(296.0 + 169.0 * _S6) / 1800.0, (88.0 + 7.0 * _S6) / 360.0,
               (-2.0 - 3.0 * _S6) / 225.0],
              [(16.0 - _S6) / 36.0, (16.0 + _S6) / 36.0, 1.0 / 9.0]])
#: Weights of the embedded error estimate (``radau5.f``'s ``DD1, DD2, DD3``).
ERROR_WEIGHTS = np.array([-(13.0 + 7.0 * _S6) / 3.0, (-13.0 + 7.0 * _S6) / 3.0, -1.0 / 3.0])


def _transformation():
    """``T`` with ``T^-1 A^-1 T = [[gamma, 0, 0], [0, alpha, -beta], [0, beta, alpha]]``:
    columns the real eigenvector of ``A^-1`` and the real and imaginary parts of the
    eigenvector of ``alpha - i beta``.
    """
    values, vectors = np.linalg.eig(np.linalg.inv(A))
    real = int(np.argmin(np.abs(values.imag)))
    low = int(np.argmin(values.imag))                 # alpha - i beta
    t = np.column_stack([vectors[:, real].real, vectors[:, low].real, vectors[:, low].imag])
    return (t, values[real].real, values[low].real, -values[low].imag)


T, GAMMA, ALPHA, BETA = _transformation()
TI = np.linalg.inv(T)
#: ``T^-1 A^-1 T``: the real eigenvalue and the complex pair of ``A^-1`` as a real block.
LAMBDA = np.array([[GAMMA, 0.0, 0.0], [0.0, ALPHA, -BETA], [0.0, BETA, ALPHA]])


def _dense_matrix():
    """``D`` (3 x 3) with ``d_r = sum_i D[r, i] z_i``: the collocation polynomial ``u`` (cubic,
    ``u(0) = y0``, ``u(c_i) = y0 + z_i``) in the form ``(1 - t) y0 + t (y1 + (1 - t)(d_0 + t
    (d_1 + t d_2)))``, i.e. ``u - (1 - t) y0 - t y1 = t (1 - t) q(t)`` with ``q`` quadratic.
    """
    nodes = np.r_[0.0, NODES]
    vander = np.vander(nodes, 4, increasing=True)
    out = np.empty((3, 3))
    for i in range(3):
        values = np.zeros(4)
        values[i + 1] = 1.0
        p = np.linalg.solve(vander, values)           # L_i, increasing powers
        if i == 2:
            p[1] -= 1.0                               # minus t z_3 (y1 = y0 + z_3)
        # p = t (1 - t)(q0 + q1 t + q2 t^2) = q0 t + (q1 - q0) t^2 + (q2 - q1) t^3 - q2 t^4
        q0 = p[1]
        q1 = p[2] + q0
        q2 = p[3] + q1
        out[:, i] = (q0, q1, q2)
    return out


#: Dense-output coefficients of the collocation polynomial (see :func:`_dense_matrix`).
DENSE = _dense_matrix()


class Newton(NamedTuple):
    """Settings of the simplified Newton iteration and of the reuse of ``J`` and the LUs.

    Attributes
    ----------
    tolerance : float
        Convergence when the predicted remaining error ``rate/(1 - rate) |dW|`` is below
        this (in units of the error scale; :func:`newton_tolerance`).
    max_iterations : int
        Iterations before the step is retried at half its size.
    reuse_rate : float
        Keep the Jacobian for the next step if the last convergence rate is at most this.
    keep_low, keep_high : float
        Keep the step size (and the LUs) if the controller's new step is within these
        ratios of the current one.
    """

    tolerance: float
    max_iterations: int = 7
    reuse_rate: float = 0.001
    keep_low: float = 1.0
    keep_high: float = 1.2


def newton_tolerance(rtol: float) -> float:
    """``radau5.f``'s default Newton tolerance ``max(10 eps / rtol, min(0.03, rtol**0.5))``."""
    return max(10.0 * EPS / rtol, min(0.03, rtol ** 0.5))


@njit(cache=True)
def transform(M, X, out):
    """``out = (M x I) X``: ``out[i] = sum_q M[i, q] X[q]`` for ``X`` of shape ``(3, m)``."""
    for i in range(3):
        for j in range(X.shape[1]):
            out[i, j] = M[i, 0] * X[0, j] + M[i, 1] * X[1, j] + M[i, 2] * X[2, j]


@njit(cache=True)
def predicted_factor(controller, err, newton_steps, max_iterations, h, h_acc, err_acc):
    """Step-size ratio after a step of error ``err``: the standard rule with the safety
    factor of ``radau5.f`` (lower after many Newton iterations) and, given the previous
    accepted step ``h_acc`` and its error ``err_acc`` (``h_acc <= 0``: none), Gustafsson's
    predictive rule; the smaller of the two, within ``[fac_min, fac_max]``.
    """
    safety = min(controller.safety, controller.safety * (1.0 + 2.0 * max_iterations)
                 / (newton_steps + 2.0 * max_iterations))
    factor = safety * err ** -0.25
    if h_acc > 0.0:
        factor = min(factor, controller.safety * (h / h_acc) * (err_acc / err ** 2) ** 0.25)
    return min(controller.fac_max, max(controller.fac_min, factor))


@njit(inline="always")
def integrate(rhs, jacobian, event, tolerances, controller, newton, y0, c, s_out, lower,
              jumps, event_mode, event_level, Y, stats, result, m):
    """Integrate ``y' = rhs(y)`` from ``s_out[0]`` to ``s_out[-1]`` with Radau IIA (order
    5), writing ``Y[i]`` at ``s_out[i]``; returns a :data:`~rheoframe.solvers.rosenbrock.STATUS`
    code.

    Parameters
    ----------
    rhs, jacobian, event
        ``rhs(y, c, out)``, ``jacobian(y, c, out)`` and the event function ``event(y, c)``.
    tolerances, controller, newton
        The error measure (:class:`~rheoframe.solvers.rosenbrock.Tolerances`), the
        step-size limits (:class:`~rheoframe.solvers.rosenbrock.Controller`: ``safety``,
        ``fac_min``, ``fac_max``, ``fac_reject``) and the Newton settings (:class:`Newton`).
    y0, c, s_out, lower, jumps, event_mode, event_level
        As :func:`rheoframe.solvers.rosenbrock.integrate`.
    Y, stats, result
        Outputs ``(n, m)``; counters (accepted, rejected, rhs and Jacobian evaluations, LU
        factorisations of the real-complex pair); ``[clock reached, event location or nan]``.
    m : int
        Number of unknowns, ``y0.size`` (the generated module's constant ``SIZE``).
    """
    n = s_out.size
    floor = tolerances.floor
    rtol = tolerances.rtol
    atol = tolerances.atol
    nit = newton.max_iterations
    s = s_out[0]
    s_end = s_out[-1]
    y = y0.copy()
    yprev = np.empty(m)
    ynew = np.empty(m)
    f0 = np.empty(m)
    u = np.empty(m)
    ev = np.empty(m)
    base = np.empty(m)
    sc = np.empty(m)
    z = np.zeros((3, m))
    w = np.zeros((3, m))
    fz = np.empty((3, m))
    g = np.empty((3, m))
    d = np.zeros((3, m))
    yt = np.empty(m)
    J = np.empty((m, m))
    E1 = np.empty((m, m))
    E2 = np.empty((m, m), dtype=np.complex128)
    b = np.empty(m, dtype=np.complex128)
    piv1 = np.empty(m, dtype=np.int64)
    piv2 = np.empty(m, dtype=np.int64)
    ymax = np.empty(m)
    for j in range(m):
        ymax[j] = floor * abs(y0[j])
    Y[0, :] = y0
    iout = 1
    result[0] = s
    result[1] = np.nan
    g_old = event(y, c) - event_level if event_mode > 0 else 0.0
    found = False
    span = s_end - s
    if span <= 0.0:
        for i in range(1, n):
            Y[i, :] = y0
        return 0
    ijump = 0
    while ijump < jumps.size and jumps[ijump] <= s:
        ijump += 1
    h = initial_step(rhs, y, c, f0, tolerances, controller, span, stats)
    if controller.first_step > 0.0:
        rhs(y, c, f0)
        stats[2] += 1
    need_jac = True      # evaluate J before the next step
    jac_fresh = False    # J was evaluated at the current y
    h_lu = -1.0          # the step the LUs were made for (< 0: none)
    have_poly = False    # the previous accepted step's polynomial may start Newton
    h_old = 0.0
    first = True
    reject = False
    from_jump = False
    faccon = 1.0
    h_acc = -1.0
    err_acc = 1e-2
    steps = 0
    while iout < n:
        if steps >= controller.max_steps:
            result[0] = s
            return 1
        h_min = max(16.0 * EPS * abs(s), 1e-300)
        while ijump < jumps.size and jumps[ijump] <= s + h_min:
            ijump += 1
        h_free = h
        h, last, at_jump = land(jumps, ijump, s, h, s_end, h_min)
        if h < h_min:
            result[0] = s
            return 2
        steps += 1
        if need_jac:
            if from_jump:
                # one-sided Jacobian just past the kink (see rosenbrock.integrate)
                delta = max(1e-8 * h, 64.0 * EPS * abs(s))
                for j in range(m):
                    yt[j] = y[j] + delta * f0[j]
                jacobian(yt, c, J)
            else:
                jacobian(y, c, J)
            stats[3] += 1
            need_jac = False
            jac_fresh = True
            h_lu = -1.0
        if h != h_lu:
            fac1 = GAMMA / h
            shift = complex(ALPHA / h, BETA / h)
            for i in range(m):
                for j in range(m):
                    E1[i, j] = -J[i, j]
                    E2[i, j] = -J[i, j]
                E1[i, i] += fac1
                E2[i, i] += shift
            _lu(E1, piv1)
            _lu(E2, piv2)
            stats[4] += 1
            h_lu = h
        fac1 = GAMMA / h
        alphn = ALPHA / h
        betan = BETA / h
        # starting values: the previous collocation polynomial, or zero
        if have_poly:
            for i in range(3):
                dense(yprev, y, d, 1.0 + NODES[i] * h / h_old, yt)
                for j in range(m):
                    z[i, j] = yt[j] - y[j]
        else:
            z[:, :] = 0.0
        transform(TI, z, w)
        faccon = max(faccon, EPS) ** 0.8
        theta = newton.reuse_rate
        converged = False
        newt = 0
        dyno_old = 1.0
        thq_old = 1.0
        while True:
            if newt >= nit:
                h *= 0.5
                break
            for i in range(3):
                for j in range(m):
                    u[j] = y[j] + z[i, j]
                rhs(u, c, fz[i])
            stats[2] += 3
            transform(TI, fz, g)
            for j in range(m):
                ev[j] = g[0, j] - fac1 * w[0, j]
                b[j] = complex(g[1, j] - alphn * w[1, j] + betan * w[2, j],
                               g[2, j] - betan * w[1, j] - alphn * w[2, j])
            _solve(E1, piv1, ev)
            _solve(E2, piv2, b)
            newt += 1
            dyno = 0.0
            for j in range(m):
                w[0, j] += ev[j]
                w[1, j] += b[j].real
                w[2, j] += b[j].imag
            transform(T, w, z)
            for j in range(m):
                sc[j] = atol[j] + rtol * max(abs(y[j]), abs(y[j] + z[2, j]), ymax[j])
                step2 = ev[j] ** 2 + b[j].real ** 2 + b[j].imag ** 2
                if sc[j] > 0.0:
                    dyno += step2 / sc[j] ** 2
                elif step2 > 0.0:
                    dyno = np.inf
            dyno = np.sqrt(dyno / (3 * m))
            if newt > 1 and newt < nit:
                thq = dyno / dyno_old
                theta = thq if newt == 2 else np.sqrt(thq * thq_old)
                thq_old = thq
                if theta < 0.99:
                    faccon = theta / (1.0 - theta)
                    dyth = faccon * dyno * theta ** (nit - 1 - newt) / newton.tolerance
                    if dyth >= 1.0:       # will not converge in the iterations left
                        qnewt = max(1e-4, min(20.0, dyth))
                        h *= 0.8 * qnewt ** (-1.0 / (4.0 + nit - 1 - newt))
                        break
                else:                     # diverging
                    h *= 0.5
                    break
            elif not np.isfinite(dyno):
                h *= 0.5
                break
            dyno_old = max(dyno, EPS)
            if faccon * dyno <= newton.tolerance:
                converged = True
                break
        if not converged:
            stats[1] += 1
            reject = True
            if not jac_fresh:
                need_jac = True
            continue
        # error estimate (radau5.f ESTRAD): (gamma/h I - J)^-1 (f(y) + sum_i e_i z_i / h)
        for j in range(m):
            base[j] = (ERROR_WEIGHTS[0] * z[0, j] + ERROR_WEIGHTS[1] * z[1, j]
                       + ERROR_WEIGHTS[2] * z[2, j]) / h
            ev[j] = f0[j] + base[j]
        _solve(E1, piv1, ev)
        for j in range(m):
            u[j] = y[j] + z[2, j] - ev[j]    # so that error_norm's ynew = y + z_3
        err, violates = error_norm(tolerances, y, u, ev, ymax, lower, ynew)
        if err >= 1.0 and (first or reject) and np.isfinite(err):
            for j in range(m):
                yt[j] = y[j] + ev[j]
            rhs(yt, c, fz[0])
            stats[2] += 1
            for j in range(m):
                ev[j] = fz[0, j] + base[j]
            _solve(E1, piv1, ev)
            for j in range(m):
                u[j] = y[j] + z[2, j] - ev[j]
            err, violates = error_norm(tolerances, y, u, ev, ymax, lower, ynew)
        if not np.isfinite(err) or err >= 1.0 or violates:
            stats[1] += 1
            if not np.isfinite(err) or violates:
                h *= controller.fac_reject
            elif first:
                h *= 0.1
            else:
                h *= predicted_factor(controller, max(err, 1e-10), newt, nit, h, -1.0, 1.0)
            reject = True
            if not jac_fresh:
                need_jac = True
            continue
        err = max(err, 1e-10)
        stats[0] += 1
        factor = predicted_factor(controller, err, newt, nit, h, h_acc, err_acc)
        h_acc = h
        err_acc = max(1e-2, err)
        dense_coefficients(DENSE, z, d)
        if at_jump:
            s_new = jumps[ijump]
            ijump += 1
        else:
            s_new = s_end if last else s + h
        if s_end - s_new <= h_min:
            last = True
            s_new = s_end
        while iout < n and (last or s_out[iout] <= s_new):
            dense(y, ynew, d, min(1.0, max(0.0, (s_out[iout] - s) / h)), yt)
            Y[iout, :] = yt
            iout += 1
        if event_mode > 0 and not found:
            g_new = event(ynew, c) - event_level
            if g_old < 0.0 <= g_new:
                result[1] = s + event_location(event, c, event_level, y, ynew, d, yt) * h
                found = True
                if event_mode == 2:
                    for i in range(iout, n):
                        if s_out[i] > result[1]:
                            Y[i, :] = np.nan
                    result[0] = result[1]
                    return 0
            g_old = g_new
        for j in range(m):
            yprev[j] = y[j]
            y[j] = ynew[j]
            ymax[j] = max(ymax[j], floor * abs(ynew[j]))
        s = s_new
        if iout >= n:
            break
        rhs(y, c, f0)
        stats[2] += 1
        h_old = h
        have_poly = not at_jump
        from_jump = at_jump
        first = False
        jac_fresh = False
        h_new = h * factor
        if reject:
            h_new = min(h_new, h)
        if at_jump and factor >= 1.0:   # a step cut short by a kink: resume the free step
            h_new = max(h_new, h_free)
        h_new = min(h_new, controller.max_step)
        reject = False
        if at_jump or theta > newton.reuse_rate:
            need_jac = True
        if at_jump or not (newton.keep_low <= h_new / h <= newton.keep_high):
            h = h_new
    result[0] = s
    return 0


def kernel_source() -> str:
    """Source of the generated module's ``radau(...)``: :func:`integrate` with the module's
    ``rhs``, ``jacobian`` and ``shear_stress`` and its ``SIZE``; the records arrive as plain
    tuples.
    """
    return ("def radau(tolerances, controller, newton, y0, c, s_out, lower, jumps, "
            "event_mode, event_level, Y, stats, result):\n"
            "    return integrate_radau(rhs, jacobian, shear_stress, Tolerances(*tolerances), "
            "Controller(*controller), Newton(*newton), y0, c, s_out, lower, jumps, "
            "event_mode, event_level, Y, stats, result, SIZE)")
