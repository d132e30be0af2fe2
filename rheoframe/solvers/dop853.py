"""Compiled DOP853: the explicit Runge-Kutta method of order 8 of Dormand & Prince, for
non-stiff problems, with Hairer's test that stops it where the problem is stiff.

Hairer, Norsett & Wanner, *Solving ODEs I*, 2nd ed., Sec. II.5 and II.10, and their Fortran
``dop853.f``: twelve stages per step, the first of them the right-hand side at the previous
step's new solution, which the error estimate needs (twelve new evaluations per step), the
error estimate that blends the
embedded orders 5 and 3, and a dense output of order 7 from three more stages, evaluated
only on steps that have outputs (or an event) inside them.  The coefficients are
``scipy.integrate``'s transcription of ``dop853.f`` (``_ivp.dop853_coefficients``); the
tests check them by the convergence order (8) and against scipy's own DOP853.

The stiffness test is ``dop853.f``'s: ``h |lambda|`` is estimated on each accepted step
from the last two stages, ``h ||f(y1) - f(u12)|| / ||y1 - u12||`` (both at the step's end);
fifteen estimates above :data:`STIFF_LIMIT` without six in a row below it end the
integration with status 4 (:data:`STIFF`).  The limit is 4.0, not ``dop853.f``'s 6.1 (the
edge of the stability region): on stiff oscillations of the tissue model (``w = 0.01``,
or ``gamma0 = 10``) the steps were held at ``h |lambda|`` of about 4-6 without reaching
6.1 often enough, and DOP853 ran 2.2x longer than RODAS5; at 4.0 it stops within a few
hundred steps (a few per cent of the run) and no non-stiff case measured stops.  A non-stiff method
forced onto a stiff problem does not fail, it crawls at the stability limit; the status
lets the caller (:class:`rheoframe.solvers.Auto`) switch to an implicit method instead.

Why it is here: on the large-amplitude oscillation (time clock, kinks of ``|gd|`` twice a
period) the tissue model is not stiff, and a compiled explicit step costs a fraction of a
Rosenbrock step (no Jacobian, no LU, no linear solves): 1.7-2.2x RODAS5's time at equal
error, on the oscillation of ``benchmarks/peers.py``.

As in :mod:`~rheoframe.solvers.rosenbrock`, :func:`integrate` takes the model's functions
as arguments and is inlined; :func:`kernel_source` is the ``dop853(...)`` each generated
module compiles with its own ``rhs`` and ``shear_stress`` and its ``SIZE``.  The first step,
the landing on kinks and the step-size rules are Rosenbrock's helpers; the error of each
unknown is measured against the same ``atol + rtol * max(|y|, |y new|, scale_floor *
max |y| so far)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _coefficients

from rheoframe.solvers.rosenbrock import EPS, accept_factor, initial_step, land, reject_factor

__all__ = ["A", "B", "C", "E3", "E5", "D", "STAGES", "STIFF", "integrate", "kernel_source"]

#: Stages of a step (the twelfth at ``c = 1``), and the stages of the dense output (16).
STAGES = 12
EXTENDED = 16
#: Stage coefficients ``(16, 16)`` (rows 13-15: the dense output's extra stages), the
#: weights ``(12,)`` of the order-8 solution, the nodes ``(16,)``, the error weights of
#: orders 3 and 5 ``(13,)`` (the 13th stage: ``f`` at the new solution) and the dense
#: output's coefficients ``(4, 16)``.
A = np.ascontiguousarray(_coefficients.A, dtype=float)
B = np.ascontiguousarray(_coefficients.B, dtype=float)
C = np.ascontiguousarray(_coefficients.C, dtype=float)
E3 = np.ascontiguousarray(_coefficients.E3, dtype=float)
E5 = np.ascontiguousarray(_coefficients.E5, dtype=float)
D = np.ascontiguousarray(_coefficients.D, dtype=float)
#: Kernel status where the stiffness test fired (next to the codes of
#: :data:`~rheoframe.solvers.rosenbrock.STATUS`).
STIFF = 4
#: ``h |lambda|`` above which a step counts as stability-limited (``dop853.f``: 6.1; see
#: the module docstring), how many such steps make the problem stiff, and how many in a
#: row below it clear the count (``dop853.f``).
STIFF_LIMIT = 4.0
STIFF_STEPS = 15
NONSTIFF_STEPS = 6


@njit(cache=True, inline="always")
def dense(y, F, x, out, m):
    """The order-7 dense output at ``x`` in [0, 1] of the step from ``y`` (coefficients
    ``F``, shape ``(7, m)``).
    """
    for j in range(m):
        v = 0.0
        for i in range(7):
            v += F[6 - i, j]
            v *= x if i % 2 == 0 else 1.0 - x
        out[j] = v + y[j]


@njit(inline="always")
def dense_coefficients(rhs, c, y, ynew, h, K, u, F, m):
    """The three extra stages and the dense-output coefficients ``F`` of the step ``y ->
    ynew`` of length ``h`` (stages ``K``, ``K[STAGES]`` = ``f(ynew)``).
    """
    for st in range(STAGES + 1, EXTENDED):
        for j in range(m):
            acc = 0.0
            for q in range(st):
                acc += A[st, q] * K[q, j]
            u[j] = y[j] + h * acc
        rhs(u, c, K[st])
    for j in range(m):
        dy = ynew[j] - y[j]
        F[0, j] = dy
        F[1, j] = h * K[0, j] - dy
        F[2, j] = 2.0 * dy - h * (K[STAGES, j] + K[0, j])
        for r in range(4):
            acc = 0.0
            for q in range(EXTENDED):
                acc += D[r, q] * K[q, j]
            F[3 + r, j] = h * acc


@njit(inline="always")
def event_location(event, c, level, y, F, yt, m):
    """Where in the step (``x`` in [0, 1]) ``event - level`` rises through 0: 60 bisections
    on the dense output (the upper end of the last bracket).
    """
    lo = 0.0
    hi = 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        dense(y, F, mid, yt, m)
        if event(yt, c) - level < 0.0:
            lo = mid
        else:
            hi = mid
    return hi


@njit(inline="always")
def integrate(rhs, event, tolerances, controller, y0, c, s_out, lower, jumps, event_mode,
              event_level, Y, stats, result, m):
    """Integrate ``y' = rhs(y)`` from ``s_out[0]`` to ``s_out[-1]`` with DOP853, writing
    ``Y[i]`` at ``s_out[i]``; returns a :data:`~rheoframe.solvers.rosenbrock.STATUS` code or
    :data:`STIFF`.

    Parameters
    ----------
    rhs, event
        ``rhs(y, c, out)`` and the event function ``event(y, c)``.
    tolerances, controller
        The error measure (:class:`~rheoframe.solvers.rosenbrock.Tolerances`) and the
        step-size control (:class:`~rheoframe.solvers.rosenbrock.Controller`, exponent
        ``-1/8``).
    y0, c, s_out, lower, jumps, event_mode, event_level
        As :func:`rheoframe.solvers.rosenbrock.integrate`.
    Y, stats, result
        Outputs ``(n, m)``; counters (accepted, rejected, rhs evaluations, stiff steps);
        ``[clock reached, event location or nan]``.
    m : int
        Number of unknowns (the generated module's constant ``SIZE``).
    """
    n = s_out.size
    rtol = tolerances.rtol
    atol = tolerances.atol
    floor = tolerances.floor
    s = s_out[0]
    s_end = s_out[-1]
    y = y0.copy()
    ynew = np.empty(m)
    u = np.empty(m)
    K = np.empty((EXTENDED, m))
    F = np.empty((7, m))
    yt = np.empty(m)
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
    h = initial_step(rhs, y, c, K[0], tolerances, controller, span, stats)
    rhs(y, c, K[0])
    stats[2] += 1
    expo = -1.0 / 8.0
    fac_max = controller.fac_max
    steps = 0
    stiff = 0
    nonstiff = 0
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
        for st in range(1, STAGES):
            for j in range(m):
                acc = 0.0
                for q in range(st):
                    acc += A[st, q] * K[q, j]
                u[j] = y[j] + h * acc
            rhs(u, c, K[st])
        for j in range(m):
            acc = 0.0
            for q in range(STAGES):
                acc += B[q] * K[q, j]
            ynew[j] = y[j] + h * acc
        rhs(ynew, c, K[STAGES])
        stats[2] += STAGES
        err5 = 0.0
        err3 = 0.0
        violates = False
        for j in range(m):
            sc = atol[j] + rtol * max(abs(y[j]), abs(ynew[j]), ymax[j])
            e5 = 0.0
            e3 = 0.0
            for q in range(STAGES + 1):
                e5 += E5[q] * K[q, j]
                e3 += E3[q] * K[q, j]
            if sc > 0.0:
                err5 += (e5 / sc) ** 2
                err3 += (e3 / sc) ** 2
            elif e5 != 0.0 or e3 != 0.0:
                err5 = np.inf
            if ynew[j] < lower[j] and y[j] >= lower[j]:
                violates = True
        if err5 == 0.0 and err3 == 0.0:
            err = 0.0
        else:
            err = abs(h) * err5 / np.sqrt(m * (err5 + 0.01 * err3))
        if not np.isfinite(err) or err > 1.0 or violates:
            stats[1] += 1
            h *= reject_factor(controller, err, expo, np.isfinite(err) and not violates)
            fac_max = 1.0
            continue
        stats[0] += 1
        # the stiffness test: h |lambda| from the last stage (u = its point, c = 1)
        num = 0.0
        den = 0.0
        for j in range(m):
            num += (K[STAGES, j] - K[STAGES - 1, j]) ** 2
            den += (ynew[j] - u[j]) ** 2
        if den > 0.0 and h * np.sqrt(num / den) > STIFF_LIMIT:
            nonstiff = 0
            stiff += 1
            stats[3] += 1
            if stiff == STIFF_STEPS:
                result[0] = s
                return STIFF
        else:
            nonstiff += 1
            if nonstiff == NONSTIFF_STEPS:
                stiff = 0
        if at_jump:
            s_new = jumps[ijump]
            ijump += 1
        else:
            s_new = s_end if last else s + h
        if s_end - s_new <= h_min:   # round-off short of the end: this step ends there
            last = True
            s_new = s_end
        g_new = event(ynew, c) - event_level if event_mode > 0 and not found else 0.0
        crossed = event_mode > 0 and not found and g_old < 0.0 <= g_new
        if crossed or (iout < n and (last or s_out[iout] <= s_new)):
            dense_coefficients(rhs, c, y, ynew, h, K, u, F, m)
            stats[2] += EXTENDED - STAGES - 1
        while iout < n and (last or s_out[iout] <= s_new):
            dense(y, F, min(1.0, max(0.0, (s_out[iout] - s) / h)), yt, m)
            Y[iout, :] = yt
            iout += 1
        if event_mode > 0 and not found:
            if crossed:
                result[1] = s + event_location(event, c, event_level, y, F, yt, m) * h
                found = True
                if event_mode == 2:   # terminal: outputs past the event are nan
                    for i in range(iout, n):
                        if s_out[i] > result[1]:
                            Y[i, :] = np.nan
                    result[0] = result[1]
                    return 0
            g_old = g_new
        for j in range(m):
            y[j] = ynew[j]
            K[0, j] = K[STAGES, j]
            ymax[j] = max(ymax[j], floor * abs(ynew[j]))
        s = s_new
        grow = accept_factor(controller, err, expo, fac_max)
        h *= grow
        if at_jump and grow >= 1.0:   # a step cut short by a kink: resume the free step
            h = max(h, h_free)
        h = min(h, controller.max_step)
        fac_max = controller.fac_max
    result[0] = s
    return 0


def kernel_source() -> str:
    """Source of the generated module's ``dop853(...)``: :func:`integrate` with the module's
    ``rhs``, ``shear_stress`` and ``SIZE``; the records arrive as plain tuples.
    """
    return ("def dop853(tolerances, controller, y0, c, s_out, lower, jumps, event_mode, "
            "event_level, Y, stats, result):\n"
            "    return integrate_dop853(rhs, shear_stress, Tolerances(*tolerances), "
            "Controller(*controller), y0, c, s_out, lower, jumps, event_mode, event_level, "
            "Y, stats, result, SIZE)")
