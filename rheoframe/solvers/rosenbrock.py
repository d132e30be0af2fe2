"""Compiled, L-stable, stiffly accurate Rosenbrock methods: RODAS4, RODAS5 and Rodas5P.

Hairer & Wanner, *Solving ODEs II*, 2nd ed., Sec. IV.7, in the W-transformed form of
``rodas.f``: per step one Jacobian, one LU factorisation of ``I/(h gamma) - J`` and one
right-hand side per stage; the last stage gives the embedded error estimate and the
method's continuous extension gives dense output.

================  ======  =====  =============  =====================================
method            stages  order  dense output   coefficients
================  ======  =====  =============  =====================================
RODAS4            6       4(3)   order 3        Hairer & Wanner (1996)
RODAS5            8       5(4)   order 4        Di Marzo (1993)
RODAS5P           8       5(4)   order 4        Steinebach (2023)
================  ======  =====  =============  =====================================

RODAS5P (Rodas5P, Steinebach, BIT Numer. Math. 63, 27 (2023)) re-optimises RODAS5's
coefficients so that the order does not drop on stiff components of Prothero-Robinson type
(``y' = -lambda (y - g(t)) + g'(t)``, ``lambda h >> 1``), where RODAS5 falls to about 2,
and gives it a dense output of order 4 there too.  Its coefficients are transcribed from
OrdinaryDiffEq.jl (``lib/OrdinaryDiffEqRosenbrock/src/rosenbrock_tableaus.jl``,
``Rodas5PTableau``), the same W-transformed form as RODAS5 here; ``tests/test_rosenbrock.py``
checks them against the independently published ``c`` and ``d`` vectors and by convergence
orders.

The whole loop (steps, step-size control, dense output, event location) runs in numba,
in parts.  A method is a :class:`Tableau` record, the error measure a :class:`Tolerances`
record, the step-size control a :class:`Controller` record with its two rules
(:func:`accept_factor`, :func:`reject_factor`); the error of a step (:func:`error_norm`),
the continuous extension (:func:`dense_coefficients`, :func:`dense`), the landing on kinks
(:func:`land`), the first step (:func:`initial_step`) and the event search
(:func:`event_location`) are separate compiled functions that :func:`integrate` calls
around the stages of each step.  A second method is a second tableau; a second controller
or error measure, a second record with its helpers.

:func:`integrate` and the helpers that call the model take the model's functions as
arguments and are inlined (``inline="always"``) into their caller: :func:`kernel_source`
is the one-line ``rosenbrock(...)`` that each generated module compiles around
:func:`integrate` with its own ``rhs``, ``jacobian`` and ``shear_stress``
(:mod:`rheoframe.constitutive.codegen`).  Calls are then direct and the compiled kernel is cached on
disk with the model's equations, so a warm process compiles nothing.  (The stages stay in
the loop's body: as an inlined helper of their own they cost 15 % more per step, in
reference counting of the work arrays.)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["Tableau", "Tolerances", "Controller", "RODAS4", "RODAS5", "RODAS5P", "METHODS",
           "integrate", "kernel_source", "STATUS"]

#: Kernel return codes.
STATUS = {0: "success", 1: "maximum number of steps reached", 2: "step size underflow",
          3: "non-finite state"}

#: Unit round-off of float64.
EPS = 2.220446049250313e-16


class Tableau(NamedTuple):
    """Coefficients of a stiffly accurate Rosenbrock method in W-transformed form.

    Stage ``i`` is ``(I/(h gamma) - J) k_i = f(y + sum_j A[i, j] k_j) + sum_j C[i, j] k_j / h``;
    the new solution is the last stage point plus ``k_last``, ``k_last`` is the error
    estimate, and ``d_r = sum_j H[r, j] k_j`` define the dense output
    ``(1 - t) y0 + t (y1 + (1 - t)(d_0 + t (d_1 + t d_2)))``.

    Attributes
    ----------
    gamma : float
        Diagonal coefficient.
    A, C : ndarray, shape (s, s)
        Stage coefficients (strictly lower triangular).
    H : ndarray, shape (3, s)
        Dense-output coefficients.
    order : float
        Order of the step-size control (the controller's exponent is ``-1 / order``).
    """

    gamma: float
    A: np.ndarray
    C: np.ndarray
    H: np.ndarray
    order: float


class Tolerances(NamedTuple):
    """The error measure of a step.

    Attributes
    ----------
    rtol : float
        Relative tolerance.
    atol : ndarray, shape (m,)
        Absolute tolerance of each unknown.
    floor : float
        Scale floor: the error of unknown ``j`` is measured against ``atol[j] + rtol *
        max(|y_j|, |y_j new|, floor * max |y_j| so far)``, so the accuracy is relative to
        each unknown's own scale (the same steps at any amplitude of the response).
    """

    rtol: float
    atol: np.ndarray
    floor: float


class Controller(NamedTuple):
    """Settings of the step-size control (the standard controller of Hairer & Wanner).

    Attributes
    ----------
    first_step : float
        First step (``<= 0``: automatic).
    max_step : float
        Largest step.
    max_steps : int
        Step limit.
    safety : float
        Safety factor on the optimal step ``h err**(-1/order)``.
    fac_min, fac_max : float
        Bounds of the step-size ratio (``fac_max`` is 1 right after a rejection).
    fac_reject : float
        Ratio after a step rejected for a non-finite error or a crossed bound.
    """

    first_step: float
    max_step: float
    max_steps: int
    safety: float = 0.9
    fac_min: float = 0.2
    fac_max: float = 6.0
    fac_reject: float = 0.25



def _lower(rows, n):
    out = np.zeros((n, n))
    for i, row in enumerate(rows):
        out[i, :len(row)] = row
    return out


RODAS4 = Tableau(
    0.25,
    _lower([[], [1.544], [0.9466785280815826, 0.2557011698983284],
            [3.314825187068521, 2.896124015972201, 0.9986419139977817],
            [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895],
            [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 1.0]],
           6),
    _lower([[], [-5.6688], [-2.430093356833875, -0.2063599157091915],
            [-0.1073529058151375, -9.594562251023355, -20.47028614809616],
            [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.7089089320616],
            [8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136,
             -6.058818238834054]], 6),
    np.array([[10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823,
               1.025137723295662, 0.0],
              [-0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386,
               -6.594389125716872, 0.0],
              [0.0] * 6]),
    4.0,
)

_R5_A6 = [-14.09640773051259, 6.925207756232704, -41.47510893210728, 2.343771018586405,
          24.13215229196062]
RODAS5 = Tableau(
    0.19,
    _lower([[], [2.0], [3.040894194418781, 1.041747909077569],
            [2.576417536461461, 1.62208306077664, -0.9089668560264532],
            [2.760842080225597, 1.446624659844071, -0.3036980084553738, 0.2877498600325443],
            _R5_A6, _R5_A6 + [1.0], _R5_A6 + [1.0, 1.0]], 8),
    _lower([[], [-10.31323885133993], [-21.04823117650003, -7.234992135176716],
            [32.22751541853323, -4.943732386540191, 19.44922031041879],
            [-20.69865579590063, -8.816374604402768, 1.260436877740897, -0.7495647613787146],
            [-46.22004352711257, -17.49534862857472, -289.6389582892057, 93.60855400400906,
             318.3822534212147],
            [34.20013733472935, -14.1553540271769, 57.823356409884, 25.83362985412365,
             1.408950972071624, -6.551835421242162],
            [42.57076742291101, -13.80770672017997, 93.98938432427124, 18.77919633714503,
             -31.5835918722337, -6.685968952921985, -5.810979938412932]], 8),
    np.array([[27.354592673333357, -6.925207756232857, 26.40037733258859, 0.5635230501052979,
               -4.699151156849391, -1.6008677469422725, -1.5306074446748028,
               -1.3929872940716344],
              [44.19024239501722, 1.3677947663381929e-13, 202.93261852171622, -35.5669339789154,
               -181.91095152160645, 3.4116351403665033, 2.5793540257308067,
               2.2435122582734066],
              [-44.0988150021747, -5.755396159656812e-13, -181.26175034586677,
               56.99302194811676, 183.21182741427398, -7.480257918273637, -5.792426076169686,
               -5.32503859794143]]),
    5.0,
)

_R5P_A6 = [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256,
           0.030198172008377946]
RODAS5P = Tableau(
    0.21193756319429014,
    _lower([[], [3.0], [2.849394379747939, 0.45842242204463923],
            [-6.954028509809101, 2.489845061869568, -10.358996098473584],
            [2.8029986275628964, 0.5072464736228206, -0.3988312541770524,
             -0.04721187230404641],
            _R5P_A6, _R5P_A6 + [1.0], _R5P_A6 + [1.0, 1.0]], 8),
    _lower([[], [-14.155112264123755], [-17.97296035885952, -2.859693295451294],
            [147.12150275711716, -1.41221402718213, 71.68940251302358],
            [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306],
            [24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125,
             -0.6610691825249471],
            [30.91273214028599, -3.1208243349937974, 77.79954646070892, 34.28646028294783,
             -19.097331116725623, -28.087943162872662],
            [37.80277123390563, -3.2571969029072276, 112.26918849496327, 66.9347231244047,
             -40.06618937091002, -54.66780262877968, -9.48861652309627]], 8),
    np.array([[25.948786856663858, -2.5579724845846235, 10.433815404888879,
               -2.3679251022685204, 0.524948541321073, 1.1241088310450404,
               0.4272876194431874, -0.17202221070155493],
              [-9.91568850695171, -0.9689944594115154, 3.0438037242978453,
               -24.495224566215796, 20.176138334709044, 15.98066361424651,
               -6.789040303419874, -6.710236069923372],
              [11.419903575922262, 2.8879645146136994, 72.92137995996029, 80.12511834622643,
               -52.072871366152654, -59.78993625266729, -0.15582684282751913,
               4.883087185713722]]),
    5.0,
)

#: The methods by name (``Rosenbrock(method=...)``).
METHODS = {"RODAS5": RODAS5, "RODAS4": RODAS4, "RODAS5P": RODAS5P}


@njit(cache=True, inline="always")
def _lu(a, piv):
    """In-place LU with partial pivoting of a small dense matrix."""
    m = a.shape[0]
    for k in range(m):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, m):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(m):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        if a[k, k] != 0.0:
            inv = 1.0 / a[k, k]
            for i in range(k + 1, m):
                a[i, k] *= inv
                f = a[i, k]
                for j in range(k + 1, m):
                    a[i, j] -= f * a[k, j]


@njit(cache=True, inline="always")
def _solve(lu, piv, b):
    """Solve ``lu x = b`` in place (``b`` becomes ``x``)."""
    m = lu.shape[0]
    for k in range(m):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(m):
        s = b[i]
        for j in range(i):
            s -= lu[i, j] * b[j]
        b[i] = s
    for i in range(m - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, m):
            s -= lu[i, j] * b[j]
        b[i] = s / lu[i, i]


@njit(cache=True)
def accept_factor(controller, err, expo, fac_max):
    """Step-size ratio after an accepted step of error ``err`` (at most ``fac_max``)."""
    if err > 0.0:
        return min(fac_max, max(controller.fac_min, controller.safety * err ** expo))
    return fac_max


@njit(cache=True)
def reject_factor(controller, err, expo, measured):
    """Step-size ratio after a rejected step; ``measured``: ``err`` is finite and the step
    crossed no bound (else the fixed ``fac_reject``).
    """
    if measured:
        return max(controller.fac_min, controller.safety * err ** expo)
    return controller.fac_reject


@njit(inline="always")
def initial_step(rhs, y, c, f, tolerances, controller, span, stats):
    """The first step: ``controller.first_step`` if set, else Hairer & Wanner's heuristic
    (first part) over the unknowns with a scale of their own (nonzero at the start or a
    real absolute tolerance); the error control corrects a poor guess within a few steps.
    """
    h_max = controller.max_step
    if controller.first_step > 0.0:
        return min(controller.first_step, span, h_max)
    rhs(y, c, f)
    stats[2] += 1
    m = y.size
    rtol = tolerances.rtol
    atol = tolerances.atol
    d0 = 0.0
    d1 = 0.0
    for j in range(m):
        sc = atol[j] + rtol * abs(y[j])
        if y[j] != 0.0 or atol[j] > 1e-100:
            d0 += (y[j] / sc) ** 2
            d1 += (f[j] / sc) ** 2
    d0 = np.sqrt(d0 / m)
    d1 = np.sqrt(d1 / m)
    h = 0.01 * d0 / d1 if (d0 > 1e-5 and d1 > 1e-5) else 1e-6 * span
    return max(min(h, span, h_max), 1e-10 * min(span, h_max))


@njit(cache=True)
def land(jumps, ijump, s, h, s_end, h_min):
    """Clip the step ``h`` from ``s`` to end on ``s_end`` or on the next kink
    ``jumps[ijump]``: ``(h, last, at_jump)``.
    """
    last = s + h >= s_end
    if last:
        h = s_end - s
    at_jump = False
    if ijump < jumps.size and jumps[ijump] < s_end and s + h >= jumps[ijump] - h_min:
        h = jumps[ijump] - s
        last = False
        at_jump = True
    return h, last, at_jump


@njit(cache=True)
def error_norm(tolerances, y, u, e, ymax, lower, ynew):
    """The new solution ``ynew = u + e`` and the step's error: ``(RMS of e / scale,
    whether an unknown crossed its lower bound)``; ``inf`` where an unknown has no scale
    yet (exactly zero, no absolute tolerance) and moved.
    """
    rtol = tolerances.rtol
    atol = tolerances.atol
    m = y.size
    err = 0.0
    violates = False
    for j in range(m):
        ynew[j] = u[j] + e[j]
        sc = atol[j] + rtol * max(abs(y[j]), abs(ynew[j]), ymax[j])
        if sc > 0.0:
            err += (e[j] / sc) ** 2
        elif e[j] != 0.0:
            err = np.inf
        if ynew[j] < lower[j] and y[j] >= lower[j]:
            violates = True
    return np.sqrt(err / m), violates


@njit(cache=True)
def dense_coefficients(H, k, d):
    """``d = H k``: the continuous extension's coefficients from the stages."""
    ns = k.shape[0]
    m = k.shape[1]
    for r in range(H.shape[0]):
        for j in range(m):
            acc = 0.0
            for q in range(ns):
                acc += H[r, q] * k[q, j]
            d[r, j] = acc


@njit(cache=True, inline="always")
def dense(y, ynew, d, theta, out):
    """Continuous extension at ``theta`` in [0, 1] (Horner form)."""
    t1 = 1.0 - theta
    for i in range(y.size):
        out[i] = t1 * y[i] + theta * (ynew[i] + t1 * (d[0, i] + theta * (d[1, i]
                                                                         + theta * d[2, i])))


@njit(inline="always")
def event_location(event, c, level, y, ynew, d, yt):
    """Where in the step (``theta`` in [0, 1]) ``event - level`` rises through 0: 60
    bisections on the continuous extension (the upper end of the last bracket).
    """
    lo = 0.0
    hi = 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        dense(y, ynew, d, mid, yt)
        if event(yt, c) - level < 0.0:
            lo = mid
        else:
            hi = mid
    return hi


@njit(inline="always")
def integrate(rhs, jacobian, event, tableau, tolerances, controller, y0, c, s_out, lower,
              jumps, event_mode, event_level, Y, stats, result, m):
    """Integrate ``y' = rhs(y)`` from ``s_out[0]`` to ``s_out[-1]``, writing ``Y[i]`` at
    ``s_out[i]``; returns a :data:`STATUS` code.

    Parameters
    ----------
    rhs, jacobian, event
        ``rhs(y, c, out)``, ``jacobian(y, c, out)`` and the event function ``event(y, c)``.
    tableau, tolerances, controller
        The method (:class:`Tableau`), the error measure (:class:`Tolerances`) and the
        step-size control (:class:`Controller`).
    y0, c, s_out
        Initial unknowns ``(m,)``, parameter vector, output clock values ``(n,)``.
    lower
        Lower bounds ``(m,)`` (invariants): a step that crosses one is rejected.
    jumps
        Increasing clock values ``(k,)`` where the right-hand side is not smooth (kinks of
        ``|rate(t)|``): a step ends exactly on each, so no step straddles one.
    event_mode, event_level
        0: no event; 1: locate the first upward crossing of ``event - level``; 2: also stop.
    Y, stats, result
        Outputs ``(n, m)``; counters (accepted, rejected, rhs and Jacobian evaluations);
        ``[clock reached, event location or nan]``.
    m : int
        Number of unknowns, ``y0.size``: the generated module passes its constant ``SIZE``,
        so that the compiler unrolls the loops over the unknowns (a quarter less time per
        step than with the run-time size).
    """
    n = s_out.size
    gamma, A, C, H, order = tableau
    floor = tolerances.floor
    ns = A.shape[0]
    s = s_out[0]
    s_end = s_out[-1]
    y = y0.copy()
    ynew = np.empty(m)
    u = np.empty(m)
    f = np.empty(m)
    k = np.empty((ns, m))
    d = np.zeros((3, m))
    yt = np.empty(m)
    W = np.empty((m, m))
    piv = np.empty(m, dtype=np.int64)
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
    h = initial_step(rhs, y, c, f, tolerances, controller, span, stats)
    expo = -1.0 / order
    fac_max = controller.fac_max
    from_jump = False
    steps = 0
    while iout < n:
        if steps >= controller.max_steps:
            result[0] = s
            return 1
        # the smallest step that still moves the clock (relative to where it is)
        h_min = max(16.0 * EPS * abs(s), 1e-300)
        while ijump < jumps.size and jumps[ijump] <= s + h_min:
            ijump += 1
        h_free = h                    # the controller's step, before clipping
        h, last, at_jump = land(jumps, ijump, s, h, s_end, h_min)
        if h < h_min:
            result[0] = s
            return 2
        steps += 1
        if from_jump:
            # the Jacobian just past the kink (one-sided): at y + delta f(y), delta << h,
            # not at the kink itself, where it would take either side's value by round-off
            rhs(y, c, f)
            stats[2] += 1
            delta = max(1e-8 * h, 64.0 * EPS * abs(s))
            for j in range(m):
                yt[j] = y[j] + delta * f[j]
            jacobian(yt, c, W)
        else:
            jacobian(y, c, W)
        stats[3] += 1
        inv = 1.0 / (h * gamma)
        for i in range(m):
            for j in range(m):
                W[i, j] = -W[i, j]
            W[i, i] += inv
        _lu(W, piv)
        for st in range(ns):
            for j in range(m):
                acc = y[j]
                for q in range(st):
                    acc += A[st, q] * k[q, j]
                u[j] = acc
            rhs(u, c, f)
            for j in range(m):
                acc = 0.0
                for q in range(st):
                    acc += C[st, q] * k[q, j]
                k[st, j] = f[j] + acc / h
            _solve(W, piv, k[st])
        stats[2] += ns
        err, violates = error_norm(tolerances, y, u, k[ns - 1], ymax, lower, ynew)
        if not np.isfinite(err) or err > 1.0 or violates:
            stats[1] += 1
            h *= reject_factor(controller, err, expo, np.isfinite(err) and not violates)
            fac_max = 1.0
            continue
        stats[0] += 1
        dense_coefficients(H, k, d)
        if at_jump:
            s_new = jumps[ijump]
            ijump += 1
        else:
            s_new = s_end if last else s + h
        if s_end - s_new <= h_min:   # round-off short of the end: this step ends there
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
                if event_mode == 2:   # terminal: outputs past the event are nan
                    for i in range(iout, n):
                        if s_out[i] > result[1]:
                            Y[i, :] = np.nan
                    result[0] = result[1]
                    return 0
            g_old = g_new
        for j in range(m):
            y[j] = ynew[j]
            ymax[j] = max(ymax[j], floor * abs(ynew[j]))
        from_jump = at_jump
        s = s_new
        grow = accept_factor(controller, err, expo, fac_max)
        h *= grow
        if at_jump and grow >= 1.0:   # a step cut short by a jump: resume the free step
            h = max(h, h_free)
        h = min(h, controller.max_step)
        fac_max = controller.fac_max
    result[0] = s
    return 0


def kernel_source() -> str:
    """Source of the generated module's ``rosenbrock(...)``: :func:`integrate` with the
    module's ``rhs``, ``jacobian`` and ``shear_stress`` (the event function) and its number
    of unknowns ``SIZE`` (a compile-time constant).

    The records arrive as plain tuples (``tuple(record)``), which numba's dispatcher
    types faster than named tuples (7 us a call less), and are named again inside.
    """
    return ("def rosenbrock(tableau, tolerances, controller, y0, c, s_out, lower, jumps, "
            "event_mode, event_level, Y, stats, result):\n"
            "    return integrate(rhs, jacobian, shear_stress, Tableau(*tableau), "
            "Tolerances(*tolerances), Controller(*controller), y0, c, s_out, lower, jumps, "
            "event_mode, event_level, Y, stats, result, SIZE)")
