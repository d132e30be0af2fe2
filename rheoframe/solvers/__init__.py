"""Integrators behind one interface: a compiled default and scipy references.

Every solver integrates a :class:`~rheoframe.codegen.CompiledSystem` from ``y0`` and
returns the states at the requested clock values with statistics.  Tolerances are
per component: ``atol`` is a float or a mapping from variable label (e.g.
``"perimeter"``, ``"orientation_xy"``) to a float.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Solver", "Event", "Solution", "SolverError", "Rosenbrock", "Scipy", "Odeint",
           "DEFAULT", "check_solver"]


class SolverError(RuntimeError):
    """An integration failed; the message names the model, parameters and clock reached."""


@dataclass(frozen=True)
class Event:
    """Locate the first upward crossing of the shear stress through ``level``.

    With ``terminal`` the integration stops there and later outputs are nan.
    """

    level: float
    terminal: bool = False


@dataclass
class Solution:
    """States at the output clock values and what it cost.

    Attributes
    ----------
    y : ndarray, shape (n, m)
        Integrated unknowns at the outputs.
    stats : dict
        ``steps``, ``rejected``, ``rhs_evaluations``, ``jacobian_evaluations``.
    event : float
        Clock value of the located event, or nan.
    """

    y: np.ndarray
    stats: dict = field(default_factory=dict)
    event: float = np.nan


class Solver(ABC):
    """The solver contract: integrate a compiled system and report what it cost.

    Subclasses are frozen dataclasses of their settings (validated on construction) and
    implement :meth:`solve` and :meth:`describe`.
    """

    @abstractmethod
    def solve(self, system, y0: np.ndarray, c: np.ndarray, s_out: np.ndarray,
              event: Event | None = None) -> Solution:
        """Integrate ``system`` from ``y0`` at ``s_out[0]``; states at every ``s_out``.

        Parameters
        ----------
        system : CompiledSystem
            The compiled equations (``rhs``, ``jacobian``, ``stress``, ...).
        y0 : ndarray, shape (m,)
            Unknowns at ``s_out[0]``.
        c : ndarray, shape (k,)
            Parameter vector.
        s_out : ndarray, shape (n,)
            Increasing clock values (strain or time) of the outputs.
        event : Event, optional
            Locate the first upward crossing of the shear stress through a level.

        Raises
        ------
        SolverError
            If the integration fails; the message names the clock reached.
        """

    @abstractmethod
    def describe(self) -> dict:
        """Name and tolerances as plain data (recorded in ``Response.info["solver"]``)."""


def check_solver(solver) -> None:
    """``TypeError`` unless ``solver`` is ``None`` or a :class:`Solver`."""
    if solver is not None and not isinstance(solver, Solver):
        raise TypeError(f"solver must be a rheoframe Solver (rheoframe.Rosenbrock(), "
                        f"rheoframe.Scipy(), rheoframe.Odeint()) or None, got {solver!r}")


def _atol_vector(atol, labels) -> np.ndarray:
    """Per-unknown absolute tolerances from a float or a ``{label: value}`` mapping."""
    if isinstance(atol, dict):
        unknown = set(atol) - set(labels)
        if unknown:
            raise ValueError(f"atol names unknown variables {sorted(unknown)}; "
                             f"variables are {labels}")
        default = atol.get("default", 1e-14)
        return np.array([float(atol.get(k, default)) for k in labels])
    return np.full(len(labels), float(atol))


def _jump_vector(jumps) -> np.ndarray:
    """Kinks of the right-hand side as a contiguous float array (empty if none)."""
    return np.ascontiguousarray([] if jumps is None else jumps, dtype=float)


def _check_tolerances(rtol: float, atol) -> None:
    if not (0 < rtol < 1):
        raise ValueError(f"rtol = {rtol!r} must satisfy 0 < rtol < 1")
    values = atol.values() if isinstance(atol, dict) else [atol]
    if any(not (float(a) >= 0) for a in values):
        raise ValueError(f"atol = {atol!r} must be >= 0")


@dataclass(frozen=True)
class Rosenbrock(Solver):
    """Compiled Rosenbrock integrator (the default): RODAS5 or RODAS4.

    Parameters
    ----------
    method : {"RODAS5", "RODAS4"}
        RODAS5 (order 5, fourth-order dense output) or RODAS4 (order 4, third-order).
    rtol : float
        Relative tolerance.
    atol : float or dict
        Absolute tolerance, per variable label if a dict (default 0: none).
    scale_floor : float
        The error of each unknown is measured against
        ``atol + rtol * max(|y|, scale_floor * max |y| so far)``: relative to the unknown's
        own scale, so the accuracy (and the steps) are the same at any amplitude of the
        response; below ``scale_floor`` of its largest value an unknown is controlled
        absolutely (decayed tails and zero crossings cost nothing extra).
    max_steps : int
        Step limit before a :class:`SolverError`.
    first_step, max_step : float
        Initial step (default: automatic) and largest step, in the integration clock.
        ``first_step = max_step = h`` with a loose tolerance gives fixed steps.
    """

    method: str = "RODAS5"
    rtol: float = 1e-7
    atol: float | dict = 0.0
    scale_floor: float = 1e-7
    max_steps: int = 1_000_000
    first_step: float | None = None
    max_step: float = np.inf

    def __post_init__(self) -> None:
        if self.method not in ("RODAS5", "RODAS4"):
            raise ValueError(f"method must be 'RODAS5' or 'RODAS4', got {self.method!r}")
        _check_tolerances(self.rtol, self.atol)
        if not 0 <= self.scale_floor <= 1:
            raise ValueError(f"scale_floor = {self.scale_floor!r} must satisfy "
                             f"0 <= scale_floor <= 1")
        if self.max_steps < 1:
            raise ValueError(f"max_steps = {self.max_steps!r} must be >= 1")
        if not self.max_step > 0 or (self.first_step is not None and not self.first_step > 0):
            raise ValueError("first_step and max_step must be > 0")

    def solve(self, system, y0, c, s_out, event: Event | None = None,
              jumps=None) -> Solution:
        """Integrate; ``jumps`` (clock values, increasing) are kinks of the right-hand
        side that every step lands on."""
        from . import rosenbrock as rb

        tab = rb.RODAS5 if self.method == "RODAS5" else rb.RODAS4
        Y = np.empty((s_out.size, y0.size))
        stats = np.zeros(4, dtype=np.int64)
        result = np.zeros(2)
        status = system.rosenbrock(tab.gamma, float(tab.order), tab.A, tab.C, tab.H, y0, c, s_out,
                                 self.rtol, _atol_vector(self.atol, system._labels),
                                 float(self.scale_floor), system.lower_bounds,
                                 _jump_vector(jumps),
                                 self.first_step or 0.0, float(self.max_step), self.max_steps,
                                 0 if event is None else 1 + event.terminal,
                                 0.0 if event is None else float(event.level), Y, stats, result)
        if status != 0:
            raise SolverError(f"{self.method} failed ({rb.STATUS[status]}) at clock "
                              f"{result[0]:.6g} of {s_out[-1]:.6g}")
        return Solution(Y, dict(zip(("steps", "rejected", "rhs_evaluations",
                                     "jacobian_evaluations"), stats.tolist(), strict=True)),
                        result[1])

    def describe(self) -> dict:
        return {"name": self.method, "rtol": self.rtol, "atol": self.atol,
                "scale_floor": self.scale_floor}


class _Counted:
    """Python wrappers of the compiled functions that count their calls."""

    def __init__(self, system, c):
        self.system, self.c = system, c
        self.nf = self.nj = 0
        m = system.size
        self._f = np.empty(m)
        self._J = np.empty((m, m))

    def f(self, t, y):
        self.nf += 1
        out = np.empty_like(self._f)
        self.system.rhs(np.ascontiguousarray(y, dtype=float), self.c, out)
        return out

    def jac(self, t, y):
        self.nj += 1
        out = np.empty_like(self._J)
        self.system.jacobian(np.ascontiguousarray(y, dtype=float), self.c, out)
        return out


@dataclass(frozen=True)
class Scipy(Solver):
    """:func:`scipy.integrate.solve_ivp` with the analytic Jacobian (the reference).

    Parameters
    ----------
    method : str
        ``"Radau"`` (default), ``"BDF"`` or ``"LSODA"``.
    rtol, atol
        Tolerances (default: the tight reference ``rtol = 1e-12``).
    """

    method: str = "Radau"
    rtol: float = 1e-12
    atol: float | dict = 1e-20

    def __post_init__(self) -> None:
        if self.method not in ("Radau", "BDF", "LSODA"):
            raise ValueError(f"method must be 'Radau', 'BDF' or 'LSODA', got {self.method!r}")
        _check_tolerances(self.rtol, self.atol)

    def solve(self, system, y0, c, s_out, event: Event | None = None,
              jumps=None) -> Solution:
        """Integrate; the span is split at ``jumps`` (kinks of the right-hand side) so no
        ``solve_ivp`` call straddles one."""
        from scipy.integrate import solve_ivp

        fn = _Counted(system, c)
        events = None
        if event is not None:
            def crossing(t, y):
                return system.shear_stress(np.ascontiguousarray(y), c) - event.level
            crossing.direction = 1.0
            crossing.terminal = event.terminal
            events = [crossing]
        inner = _jump_vector(jumps)
        inner = inner[(inner > s_out[0]) & (inner < s_out[-1])]
        edges = np.concatenate([[s_out[0]], inner, [s_out[-1]]])
        y = np.full((s_out.size, y0.size), np.nan)
        located, nlu, state = np.nan, 0, np.asarray(y0, dtype=float)
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            inside = (s_out >= a) & ((s_out < b) | (b == s_out[-1]))
            t_eval = np.union1d(s_out[inside], [a, b])
            sol = solve_ivp(fn.f, (a, b), state, method=self.method, t_eval=t_eval,
                            jac=fn.jac, rtol=self.rtol,
                            atol=_atol_vector(self.atol, system.labels()),
                            events=events if np.isnan(located) else None)
            if not sol.success:
                raise SolverError(f"solve_ivp {self.method} failed at clock {sol.t[-1]:.6g} "
                                  f"of {s_out[-1]:.6g}: {sol.message}")
            nlu += int(sol.nlu)
            rows = np.searchsorted(s_out, sol.t[np.isin(sol.t, s_out[inside])])
            y[rows] = sol.y.T[np.isin(sol.t, s_out[inside])]
            if np.isnan(located) and events is not None and sol.t_events[0].size:
                located = float(sol.t_events[0][0])
                if event.terminal:
                    break
            state = sol.y[:, -1]
        return Solution(y, {"lu_decompositions": nlu, "rhs_evaluations": fn.nf,
                            "jacobian_evaluations": fn.nj}, located)

    def describe(self) -> dict:
        return {"name": f"solve_ivp-{self.method}", "rtol": self.rtol, "atol": self.atol}


@dataclass(frozen=True)
class Odeint(Solver):
    """:func:`scipy.integrate.odeint` (LSODA, Fortran) with the analytic Jacobian."""

    rtol: float = 1e-10
    atol: float | dict = 1e-20

    def __post_init__(self) -> None:
        _check_tolerances(self.rtol, self.atol)

    def solve(self, system, y0, c, s_out, event: Event | None = None,
              jumps=None) -> Solution:
        """Integrate; ``jumps`` (kinks of the right-hand side) are odeint's ``tcrit``."""
        from scipy.integrate import odeint

        if event is not None:
            raise ValueError("Odeint does not locate events; use Rosenbrock or Scipy")
        fn = _Counted(system, c)
        y, info = odeint(fn.f, y0, s_out, Dfun=fn.jac, tfirst=True, rtol=self.rtol,
                         atol=_atol_vector(self.atol, system.labels()), full_output=True,
                         mxstep=1_000_000, tcrit=None if jumps is None else _jump_vector(jumps))
        if info["message"] != "Integration successful.":
            raise SolverError(f"odeint failed: {info['message']}")
        return Solution(y, {"steps": int(info["nst"][-1]), "rhs_evaluations": fn.nf,
                            "jacobian_evaluations": fn.nj})

    def describe(self) -> dict:
        return {"name": "odeint", "rtol": self.rtol, "atol": self.atol}


DEFAULT = Rosenbrock()
