"""Stress-controlled simple shear (creep): the shear rate as an unknown fixed by the stress.

Imposing ``Sigma_xy(t) = S0`` makes the signed shear rate ``gd`` an algebraic unknown of the
time-clock system ``y' = f(y, gd)``: an index-2 DAE in ``(y, gd)``.  One differentiation of
the constraint gives the index-1 system's hidden condition

    g(y, gd) = d Sigma_xy / dt = grad Sigma_xy(y) . f(y, gd) = 0,

(the compiled ``stress_rate``), solved for ``gd`` at every state (:func:`constrained_rate`):
a scalar root per branch ``gd >= 0`` and ``gd <= 0``, on which ``g`` is affine in the
models shipped here (then the first secant step is exact), polished by secant steps and a
bracketing (Brent) fallback otherwise.  The reduced ODE ``y' = f(y, gd(y))``, with the strain
``gamma' = gd`` appended, is integrated by scipy's LSODA (or Radau), through the solver
layer's :meth:`rheoframe.solvers.Scipy.integrate`, with a chain-rule Jacobian.  (LSODA: a
few thousand evaluations per run; scipy's Radau stalls at small steps in the approach to
steady flow at rtol 1e-10, ten times the cost or more.)

The reduction conserves ``Sigma_xy`` exactly, so only integration error makes it drift; a
Baumgarte term removes that drift, ``g(y, gd) = -k (Sigma_xy(y) - S0)``: the residual decays
as ``exp(-k t)`` instead of accumulating (``k = 10 / duration``, see :func:`creep`).  The
achieved ``max |Sigma_xy - S0| / S0`` is reported.

The start is the instantaneous stress jump: the exact step strain ``g0`` (the ``rate -> inf``
limit of :mod:`rheoframe.solving.step`) with ``Sigma_xy = S0`` right after it, found by Brent's
method on the step map.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow, ShearStress
from rheoframe.solvers import Scipy, Solver, SolverError
from rheoframe.solving.bind import bind, to_fields
from rheoframe.solving.integrate import check_times
from rheoframe.solving.step import instantaneous_step

if TYPE_CHECKING:
    from rheoframe.constitutive.model import ConstitutiveModel

__all__ = ["CreepError", "step_for_stress", "constrained_rate", "check_holdable", "creep",
           "respond_to_stress"]

MAX_STEP_STRAIN = 1e3   # largest instantaneous step searched for the stress jump
STEP_XTOL = 1e-15       # tolerance on g0 relative to its bracket; the step map is exact to 1e-12
ROOT_RTOL = 1e-13       # |g(gd)| below ROOT_RTOL * (terms of g) counts as a root
BAUMGARTE = 10.0        # k times the duration of the run
BAUMGARTE_FLOOR = 1e-2  # smallest k, as a fraction of the fastest material rate at t = 0+
METHODS = ("LSODA", "Radau", "BDF")
DIFFERENCE = 1e-7       # relative step of the one-sided differences in the Jacobian
MAX_EVALUATIONS = 50_000  # right-hand sides + Jacobians per run (normal runs: < 3,000)
BRENT_ITERATIONS = 200


class CreepError(SolverError):
    """The imposed stress cannot be held: no step reaches it, no rate keeps it constant,
    or the integration failed; the message names the model, the stress and the time.
    """


def step_for_stress(model: ConstitutiveModel, stress: float, *,
                    max_strain: float = MAX_STEP_STRAIN) -> tuple[float, dict]:
    """The exact instantaneous step strain ``g0`` that raises ``Sigma_xy`` from rest to
    ``stress``, and the state right after it.

    Parameters
    ----------
    model : ConstitutiveModel
        A continuum model.
    stress : float
        Target shear stress ``S0 > 0`` (stress units).
    max_strain : float
        Largest step searched (dimensionless).

    Returns
    -------
    g0 : float
        The first step strain (on a grid doubling from ``1e-6``, then refined by Brent's
        method) with ``Sigma_xy(step(g0)) = stress`` (dimensionless).
    state : dict
        The state after that step (``initial`` for ``model.respond``).

    Raises
    ------
    CreepError
        If no step up to ``max_strain`` reaches ``stress``.
    """
    flow = Flow.simple_shear(0.0)

    def excess(g0: float) -> float:
        bound = bind(model, flow, instantaneous_step(model, g0) if g0 > 0 else None, "time")
        return bound.system.shear_stress(bound.y0, bound.constants) - stress

    lo, hi = 0.0, 1e-6
    while excess(hi) < 0:
        if hi >= max_strain:
            raise CreepError(f"{model!r} cannot support the shear stress {stress:g} at "
                             f"t = 0+: no instantaneous step up to strain {max_strain:g} "
                             f"reaches it")
        lo, hi = hi, min(2 * hi, max_strain)
    g0 = hi if excess(hi) == 0 else brentq(excess, lo, hi, xtol=STEP_XTOL * hi, rtol=1e-15)
    return g0, instantaneous_step(model, g0)


def constrained_rate(system, y: np.ndarray, c: np.ndarray, shift: float = 0.0,
                     previous: float = 0.0, max_rate: float = np.inf) -> float:
    """The signed shear rate ``gd`` with ``d Sigma_xy / dt + shift = 0`` at state ``y``.

    Parameters
    ----------
    system : CompiledSystem
        Time-clock simple-shear system (constant waveform; ``c[-1]`` is the rate).
    y : ndarray, shape (m,)
        The unknowns.
    c : ndarray, shape (k,)
        Parameter vector; its last entry is overwritten with trial rates (a work array).
    shift : float
        Added to ``d Sigma_xy / dt`` (stress/time): the Baumgarte term ``k (Sigma - S0)``.
    previous : float
        The rate a moment before (1/time): of the branches with a root, the one of its sign
        is taken (continuity); ``gd >= 0`` first at ``0``.
    max_rate : float
        Rates beyond ``max_rate`` (1/time) count as divergent (no root); by default only a
        branch on which ``g`` never changes sign (within 60 secant or doubling steps, or
        before ``g`` overflows) has none.

    Returns
    -------
    float
        The rate ``gd`` (1/time), or nan where neither branch has a root within
        ``|gd| <= max_rate``.
    """
    out = np.empty((2, 2))

    def g(rate: float) -> float:
        c[-1] = rate
        system.stress_rate(y, c, out)
        return out[0, 1] + shift

    g0 = g(0.0)
    if g0 == 0.0:
        return 0.0
    order = (1.0, -1.0) if previous >= 0 else (-1.0, 1.0)
    for sign in order:
        root = _branch_root(g, g0, sign, max(abs(previous), 1e-3), max_rate)
        if root is not None:
            return root
    return np.nan


def _branch_root(g, g0: float, sign: float, scale: float, max_rate: float) -> float | None:
    """Root of ``g(sign x)`` over ``0 < x <= max_rate`` from ``g(0) = g0``: secant steps
    (exact at once where ``g`` is affine on the branch), bracketed by Brent's method where
    the secant stalls; ``None`` if there is none, or if the first trial rate moves ``g`` by
    no more than its round-off (``ROOT_RTOL`` of ``|g(0)|``): a flat branch, on which a
    secant root would be a quotient of round-off (the tissue model's liquids above the
    holdable stress).
    """
    x0, f0 = 0.0, g0
    x1 = scale
    f1 = g(sign * x1)
    for _ in range(60):
        if not (np.isfinite(f1) and np.isfinite(x1)):
            return None                       # g overflowed before changing sign
        tol = ROOT_RTOL * (abs(g0) + abs(f1 - g0))
        if abs(f1) <= tol:
            return sign * x1
        if np.sign(f1) != np.sign(g0):
            root, _ = brentq(lambda x: g(sign * x), x0, x1, xtol=1e-300, rtol=1e-15,
                             maxiter=BRENT_ITERATIONS, full_output=True, disp=False)
            # Unconverged only for a vanishing rate (the bracket still far above xtol after
            # BRENT_ITERATIONS halvings at most): the rate is then known to within a bracket
            # of 2^-BRENT_ITERATIONS of the first, far below what g resolves.
            return sign * root
        if x0 == 0 and abs(f1 - g0) <= ROOT_RTOL * abs(g0):
            return None                       # flat: the rate does not move g
        slope = (f1 - f0) / (x1 - x0)
        step = -f1 / slope if slope != 0 else np.inf
        x_new: float | None = x1 + step if 0 < step < np.inf else 2 * x1
        if x_new > max_rate:  # type: ignore[operator]  # not None here
            x_new = max_rate if x1 < max_rate else None
        if x_new is None:
            return None
        x0, f0 = x1, f1
        x1, f1 = x_new, g(sign * x_new)
    return None


class _Reduced:
    """The reduced ODE ``(y, gamma)' = (f(y, gd(y)), gd(y))`` and its Jacobian.

    ``gd(y)`` solves ``g(y, gd) + k (Sigma_xy(y) - S0) = 0`` (:func:`constrained_rate`) on
    the branch of the last rate found (continuity).  The Jacobian is the chain rule,
    ``d f/d y + (d f/d gd) (d gd/d y)``, ``d gd/d y = -(d g/d y + k grad Sigma) / (d g/d gd)``:
    ``d f/d y`` compiled, the rest by one-sided differences of the compiled functions (it only
    steers the implicit integrator's Newton iteration; the accuracy does not depend on it).
    """

    def __init__(self, system, c: np.ndarray, stress: float, k: float, max_rate: float,
                 who: str, max_evaluations: int = MAX_EVALUATIONS) -> None:
        self.system, self.c, self.stress, self.k = system, c, stress, k
        self.max_rate, self.who = max_rate, who
        self.work = c.copy()
        self.previous = 0.0
        self.m = system.size
        self.evaluations, self.max_evaluations = 0, max_evaluations

    def _count(self, t: float, y: np.ndarray) -> None:
        """Bound the work: a ``CreepError`` naming ``t`` past ``max_evaluations`` calls."""
        self.evaluations += 1
        if self.evaluations > self.max_evaluations:
            raise CreepError(f"{self.who}: gave up at t = {t:.6g} (strain {y[self.m]:.6g}) "
                             f"after {self.max_evaluations} right-hand-side and Jacobian "
                             f"evaluations (a run normally takes < 3000): the integrator "
                             f"stalls; shorten the duration or loosen rtol")

    def _g(self, x: np.ndarray, rate: float) -> float:
        """``d Sigma_xy / dt + k (Sigma_xy - S0)`` at unknowns ``x`` and ``rate``."""
        out = np.empty((2, 2))
        self.work[-1] = rate
        self.system.stress_rate(x, self.work, out)
        return out[0, 1] + self.k * (self.system.shear_stress(x, self.c) - self.stress)

    def _f(self, x: np.ndarray, rate: float) -> np.ndarray:
        out = np.empty(self.m)
        self.work[-1] = rate
        self.system.rhs(x, self.work, out)
        return out

    def rate(self, t: float, y: np.ndarray) -> float:
        """``gd(y)`` (1/time); ``CreepError`` naming ``t`` where there is none."""
        x = np.ascontiguousarray(y[:self.m])
        shift = self.k * (self.system.shear_stress(x, self.c) - self.stress)
        rate = constrained_rate(self.system, x, self.work, shift, self.previous, self.max_rate)
        if not np.isfinite(rate):
            raise CreepError(f"{self.who}: no shear rate with |rate| <= {self.max_rate:g} "
                             f"keeps the stress constant at t = {t:.6g} (strain "
                             f"{y[self.m]:.6g}); the constraint cannot be satisfied")
        self.previous = rate
        return rate

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        self._count(t, y)
        rate = self.rate(t, y)
        return np.append(self._f(np.ascontiguousarray(y[:self.m]), rate), rate)

    def jacobian(self, t: float, y: np.ndarray) -> np.ndarray:
        self._count(t, y)
        m = self.m
        x = np.ascontiguousarray(y[:m])
        rate = self.rate(t, y)
        dr = DIFFERENCE * max(abs(rate), DIFFERENCE) * (1.0 if rate >= 0 else -1.0)
        g0 = self._g(x, rate)
        f0 = self._f(x, rate)
        dg_drate = (self._g(x, rate + dr) - g0) / dr
        if not (np.isfinite(dg_drate) and dg_drate != 0):
            raise CreepError(f"{self.who}: no shear rate keeps the stress constant at "
                             f"t = {t:.6g} (strain {y[m]:.6g}): the rate no longer moves "
                             f"d Sigma_xy / dt, the constraint is singular")
        df_drate = (self._f(x, rate + dr) - f0) / dr
        grad = np.empty(m)
        for i in range(m):
            h = DIFFERENCE * max(abs(x[i]), DIFFERENCE)
            xi = x.copy()
            xi[i] += h
            grad[i] = -(self._g(xi, rate) - g0) / h / dg_drate
        jf = np.empty((m, m))
        self.work[-1] = rate
        self.system.jacobian(x, self.work, jf)
        J = np.zeros((m + 1, m + 1))
        J[:m, :m] = jf + np.outer(df_drate, grad)
        J[m, :m] = grad
        return J


def check_holdable(system, x: np.ndarray, c: np.ndarray, who: str, step_strain: float,
                   max_rate: float = np.inf) -> float:
    """The shear rate that holds the stress right after the jump, or a ``CreepError``.

    Parameters
    ----------
    system : CompiledSystem
        Time-clock simple-shear system.
    x : ndarray, shape (m,)
        Unknowns right after the stress jump.
    c : ndarray, shape (k,)
        Parameter vector (not modified).
    who : str
        Names the run in the message.
    step_strain : float
        The jump ``g0`` (dimensionless), for the message.
    max_rate : float
        Largest rate searched (1/time).

    Returns
    -------
    float
        The rate ``gd(0+)`` (1/time).

    Raises
    ------
    CreepError
        If no rate of either sign keeps ``d Sigma_xy / dt = 0``: the stress grows by itself
        after the jump faster than any flow relaxes it.  In the tissue model this is a
        liquid (``p0 >= p0*``, where ``p(0+) - p0 = sigma_xy(0+) = g0``) above about the
        flow-curve stress at rate 1.3-1.5: the perimeter's relaxation towards
        ``p0* + alpha sigma:sigma`` stiffens it, and reverse shear raises ``p`` (by
        ``|gd|``) exactly as fast as it lowers ``sigma_xy``, so no rate slows the rise.
    """
    rate = constrained_rate(system, x, c.copy(), 0.0, 0.0, max_rate)
    if np.isfinite(rate):
        return rate
    out = np.empty((2, 2))
    work = c.copy()
    work[-1] = 0.0
    system.stress_rate(x, work, out)
    bound = "" if np.isinf(max_rate) else f" up to |rate| = {max_rate:g}"
    raise CreepError(f"{who}: the stress cannot be held after the jump (step strain "
                     f"{step_strain:.6g}): at rest it grows at d Sigma_xy/dt = "
                     f"{out[0, 1]:.6g} (stress/time) and no shear rate of either sign{bound} "
                     f"slows it: the material stiffens faster than it can flow; a smaller "
                     f"stress can be held (docs/creep.md, 'Errors')")


def _fastest_rate(system, x: np.ndarray, c: np.ndarray, rate: float) -> float:
    """Largest row sum of ``|d f / d y|`` at ``x`` and ``rate`` (1/time): the fastest rate."""
    work = c.copy()
    work[-1] = rate
    jac = np.empty((system.size, system.size))
    system.jacobian(x, work, jac)
    return float(np.abs(jac).sum(axis=1).max())


def creep(model: ConstitutiveModel, stress: float, times, *, rtol: float = 1e-10,
          method: str = "LSODA", max_rate: float = np.inf, label: str | None = None,
          max_evaluations: int = MAX_EVALUATIONS) -> Response:
    """Creep of ``model`` under the shear stress ``stress`` switched on at ``t = 0`` from rest.

    Parameters
    ----------
    model : ConstitutiveModel
        A continuum model.
    stress : float
        Imposed shear stress ``S0 > 0`` (stress units).
    times : ndarray, shape (n,)
        Output times (time), ``times[0] = 0`` (the state right after the stress jump),
        increasing, ``n >= 2``.
    rtol : float
        Relative tolerance of the integration; absolute tolerances are ``rtol * 1e-3`` times
        each unknown's size right after the jump (the largest size for an unknown that is 0).
    method : {"LSODA", "Radau", "BDF"}
        scipy integrator (all given the chain-rule Jacobian).
    max_rate : float
        Rates beyond it (1/time) count as a divergence of the rate (default: none; holding a
        large stress right after the jump can take reverse rates of ``1e9`` and more near
        ``p0*``, for a moment).
    label : str, optional
        Names the caller (a protocol) in error messages.
    max_evaluations : int
        Bound on the right-hand-side and Jacobian evaluations (normal runs take fewer than
        3,000); past it the run stops with a ``CreepError`` naming the time reached.

    Returns
    -------
    Response
        ``time``, ``strain`` (``gamma(t)``, including the jump ``g0``), stress and fields;
        the output ``rate`` (``gd(t)``, 1/time); ``info`` holds ``"step_strain"`` (``g0``),
        ``"constraint_error"``
        (``max |Sigma_xy - S0| / S0`` over the outputs), ``"baumgarte"`` (``k``, 1/time)
        and the solver statistics.

    Raises
    ------
    ValueError
        For a stress that is not finite and ``> 0``, bad ``times`` or an unknown method.
    CreepError
        If no step reaches ``stress`` at ``t = 0+``, if the stress cannot be held right after
        the jump (:func:`check_holdable`), if no rate holds ``Sigma_xy`` constant
        (or it diverges) at some time, if the integration fails or stalls past
        ``max_evaluations``; the time reached is named.

    Notes
    -----
    Baumgarte stabilisation with ``k = max(BAUMGARTE / duration, BAUMGARTE_FLOOR * |J|)``,
    ``|J|`` the largest row sum of ``|d f / d y|`` right after the jump: a residual
    ``Sigma_xy - S0`` can no longer grow secularly over the run; it is driven only by the
    local error (``~ rtol``) and stays of that order (measured ``< 1e-9``, mostly the
    interpolation to the output times).  ``k`` is slow against the material's fastest rate,
    so it adds no stiffness, and fast against the difference Jacobian's error along the
    constraint (see the module notes).
    """
    if not (np.isfinite(stress) and stress > 0):
        raise ValueError(f"stress = {stress!r} must be a finite number > 0")
    times = check_times(times)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if times.size < 2 or times[0] != 0:
        raise ValueError("times must start at 0 (right after the stress jump) and have n >= 2")
    who = f"{label or 'creep'} of {model!r} at stress {stress:g}"
    try:
        g0, state = step_for_stress(model, stress)
    except CreepError as exc:
        raise CreepError(f"{label or 'creep'}: {exc}") from None
    flow = Flow.simple_shear(0.0)
    params = model.parameters
    bound = bind(model, flow, state, "time")
    system, c, x0 = bound.system, bound.constants, bound.y0
    rate0 = check_holdable(system, x0, c, who, g0, max_rate)
    k = max(BAUMGARTE / times[-1], BAUMGARTE_FLOOR * _fastest_rate(system, x0, c, rate0))
    reduced = _Reduced(system, c, stress, k, max_rate, who, max_evaluations)
    y0 = np.append(x0, g0)
    m = system.size
    size = np.abs(y0)
    atol = 1e-3 * rtol * np.where(size > 0, size, size.max())
    try:
        sol = Scipy(method, rtol=rtol).integrate(reduced.rhs, y0, times, jac=reduced.jacobian,
                                                 atol=atol)
    except CreepError:
        raise
    except SolverError as exc:
        raise CreepError(f"{who}: the integration failed: {exc}") from None
    if not np.all(np.isfinite(sol.y)):
        reached = times[np.isfinite(sol.y).all(axis=1)]
        raise CreepError(f"{who}: the integration failed after t = "
                         f"{reached[-1] if reached.size else 0.0:.6g}: non-finite state")
    Y = np.ascontiguousarray(sol.y[:, :m])
    reduced.previous = 0.0
    rates = np.array([reduced.rate(t, y) for t, y in zip(times, sol.y, strict=True)])
    out = np.empty((times.size, 2, 2))
    system.stress_history(Y, reduced.c, out)
    strain = sol.y[:, m]
    info = {"step_strain": g0, "stress": stress,
            "constraint_error": float(np.max(np.abs(out[:, 0, 1] - stress)) / stress),
            "baumgarte": reduced.k, "solver": f"scipy {method} rtol={rtol:g}",
            "stats": sol.stats,
            "clock": "time", "variables": system.labels() + ["strain"]}
    return Response(stress=out, fields=to_fields(model, system, Y, params, 1.0),
                    parameters=params, model=type(model).__name__,
                    flow={"kind": "simple_shear", "rate": None, "control": "stress",
                          "stress": stress, "shape": [list(r) for r in flow.shape],
                          "frequency": None},
                    info=info, time=times, strain=strain, outputs={"rate": rates})


def respond_to_stress(model: ConstitutiveModel, loading: ShearStress, times, *,
                      solver: Solver | None = None, initial=None, events=None,
                      stop_at_event: bool = False) -> Response:
    """The driver of :meth:`ConstitutiveModel.respond
    <rheoframe.constitutive.model.ConstitutiveModel.respond>` for a
    :class:`~rheoframe.flow.ShearStress` loading: :func:`creep` from rest.

    ``solver`` sets the integration: a :class:`~rheoframe.solvers.Scipy` solver with one of
    :data:`METHODS` is used as it is (its ``rtol``); any other solver gives its ``rtol`` to
    LSODA (the method :func:`creep` uses by default); None: :func:`creep`'s defaults.
    A creep starts from rest and has no events: ``initial`` or ``events`` raise
    ``ValueError`` (``stop_at_event`` has nothing to stop at).
    """
    if initial is not None or events:
        raise ValueError("a ShearStress loading starts from rest and takes no initial state "
                         "or events")
    if isinstance(solver, Scipy) and solver.method in METHODS:
        return creep(model, loading.stress, times, method=solver.method, rtol=solver.rtol)
    if solver is not None:
        rtol = getattr(solver, "rtol", None)
        if rtol is None:
            raise TypeError(f"{solver!r} has no rtol to integrate a creep at")
        return creep(model, loading.stress, times, rtol=float(rtol))
    return creep(model, loading.stress, times)
