"""Steady states of continuum models by integration, verified by Newton and stability.

Used when a model has no closed form for a flow (or when asked to check one): integrate
from rest in growing strain windows; after each window polish the end state with Newton's
method on ``rhs(y) = 0`` (analytic Jacobian) and accept it only if Newton converges close
to the integrated state and every Jacobian eigenvalue has a negative real part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rheoframe.constitutive.codegen import CompiledSystem
from rheoframe.flow import Flow
from rheoframe.solvers import DEFAULT, SolverError
from rheoframe.solving.bind import bind, to_fields

__all__ = ["integrate_steady_state", "IntegratedSteadyState"]


@dataclass(frozen=True, eq=False)
class IntegratedSteadyState:
    """A steady state reached by :func:`integrate_steady_state`.

    Attributes
    ----------
    y : ndarray, shape (m,)
        The steady unknowns of ``system`` (the Newton root).
    system : CompiledSystem
        The compiled system integrated (pruned at rest, the flow's clock).
    constants : ndarray, shape (k,)
        Its parameter vector ``c``.
    strain : float
        Strain integrated before acceptance.
    """

    y: np.ndarray
    system: CompiledSystem
    constants: np.ndarray
    strain: float


def _newton(system, y, c, tol: float, max_iter: int = 50):
    f = np.empty(y.size)
    J = np.empty((y.size, y.size))
    x = y.copy()
    for _ in range(max_iter):
        system.rhs(x, c, f)
        system.jacobian(x, c, J)
        try:
            dx = np.linalg.solve(J, -f)
        except np.linalg.LinAlgError:       # singular: no isolated steady state here
            return None, None
        x += dx
        if np.all(np.abs(dx) <= tol * (np.abs(x) + 1e-300)):
            system.rhs(x, c, f)
            system.jacobian(x, c, J)
            return x, J
    return None, None


def integrate_steady_state(model, flow: Flow, *, solver=None, window: float = 20.0,
                           max_strain: float = 1e5,
                           tol: float = 1e-10) -> IntegratedSteadyState:
    """Steady state of ``model`` under ``flow`` reached from rest by integration.

    Parameters
    ----------
    model : ConstitutiveModel
    flow : Flow
        Steady flow, ``flow.rate > 0``.
    solver : Solver, optional
        Integrator for the windows (default :class:`~rheoframe.solvers.Rosenbrock`).
    window : float
        First strain window; each further window doubles the strain reached.
    max_strain : float
        Give up (``SolverError``) past this strain.
    tol : float
        Relative Newton tolerance; the integrated state must agree with the Newton root to
        ``sqrt(tol)`` relative for it to count as reached.

    Returns
    -------
    IntegratedSteadyState
        The steady unknowns, the system and parameter vector used, the strain reached.
    """
    if flow.rate <= 0:
        raise ValueError(f"flow rate must be > 0, got {flow.rate!r}")
    solver = DEFAULT if solver is None else solver
    bound = bind(model, flow)
    system, c, y = bound.system, bound.constants, bound.y0
    start, end = 0.0, window
    while start < max_strain:
        try:
            y = solver.solve(system, y, c, np.array([start, end])).y[-1].copy()
        except SolverError as exc:
            raise SolverError(f"{model!r}: integrating towards a steady {flow.kind} state at "
                              f"rate {flow.rate:g}: {exc}") from None
        root, J = _newton(system, y, c, tol)
        if root is not None:
            close = np.all(np.abs(root - y) <= np.sqrt(tol) * (np.abs(root) + np.sqrt(tol)))
            if close and np.all(np.linalg.eigvals(J).real < 0):
                return IntegratedSteadyState(root, system, c, end)
        start, end = end, 2 * end
    raise SolverError(f"{model!r}: no steady {flow.kind} state at rate {flow.rate:g} "
                      f"reached by strain {start:g}")


def steady_fields(model, system: CompiledSystem, Y: np.ndarray, c: np.ndarray,
                  rate: float) -> tuple[np.ndarray, dict]:
    """Stress ``(n, 2, 2)`` and fields (by name, leading axis ``n``) of steady unknowns
    ``Y`` ``(n, m)`` of ``system`` with parameter vector ``c`` ``(k,)`` at ``rate``.
    """
    Y = np.ascontiguousarray(Y)
    stress = np.empty((Y.shape[0], 2, 2))
    system.stress_history(Y, c, stress)
    return stress, to_fields(model, system, Y, model.parameters, rate)
