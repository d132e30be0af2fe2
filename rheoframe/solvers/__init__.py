"""Integrators behind one interface: compiled Rosenbrock and Radau IIA, the automatic
choice between them (:class:`Auto`, the default, :data:`DEFAULT`) and scipy references.

Every :class:`Solver` integrates a :class:`~rheoframe.constitutive.codegen.CompiledSystem`
from ``y0`` and returns the states at the requested clock values (:class:`Solution`) with statistics
under the same keys (:data:`STATISTICS`; ``None`` where a solver does not count one).
Tolerances are per component: ``atol`` is a float or a mapping from variable label (e.g.
``"perimeter"``, ``"orientation_xy"``) to a float.

Events are general: an :class:`Event` is any function ``g(clock, y)`` of the state crossing
a ``level``, upwards, downwards or either way, optionally terminal.  The scipy references
locate them with ``solve_ivp``'s event machinery; the compiled Rosenbrock and Radau locate
the upward shear-stress crossing inside their kernels and any other event by root finding
on re-integrated sub-intervals between the outputs that bracket it (so a crossing and its
return between two outputs go unseen: give outputs that resolve the event).

The scipy integrators are reached only here: :meth:`Scipy.integrate` takes any right-hand
side (creep's reduced system, the instantaneous-step limit), so nothing outside this layer
calls ``solve_ivp``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from copy import copy
from dataclasses import dataclass, field

import numpy as np

from rheoframe.validation import Integer, real

__all__ = ["Solver", "Event", "Solution", "SolverError", "StiffnessError", "Rosenbrock", "Radau",
           "DOP853", "Auto", "Scipy", "Odeint", "DEFAULT", "STATISTICS", "RADAU_BELOW",
           "DOP853_RTOL", "check_solver"]

#: Keys of ``Solution.stats`` (and ``Response.info["stats"]``), the same for every solver.
STATISTICS = ("steps", "rejected", "rhs_evaluations", "jacobian_evaluations",
              "lu_decompositions")
#: ``direction`` of an :class:`Event` by name.
DIRECTIONS = {"up": 1, "down": -1, "either": 0}


class SolverError(RuntimeError):
    """An integration failed; the message names the model, parameters and clock reached."""


class StiffnessError(SolverError):
    """An explicit method (:class:`DOP853`) found the problem stiff and stopped: use an
    implicit one (:class:`Rosenbrock`, :class:`Radau`), or :class:`Auto`, which switches.

    Attributes
    ----------
    stats : dict
        What the stopped run cost (the :data:`STATISTICS` keys).
    """

    def __init__(self, message: str, stats: dict | None = None):
        super().__init__(message)
        self.stats = dict(stats or {})


@dataclass(frozen=True)
class Event:
    """The first crossing of ``function(clock, y)`` through ``level``.

    Parameters
    ----------
    level : float
        The level crossed.
    terminal : bool
        Stop there: later outputs are nan.
    direction : int
        ``1`` upward (default), ``-1`` downward, ``0`` either way.
    function : callable, optional
        ``g(clock, y) -> float`` of the clock value and the unknowns ``y`` (shape
        ``(m,)``); default: the system's shear stress.
    name : str
        Names the event in results.
    """

    level: float
    terminal: bool = False
    direction: int = 1
    function: Callable[[float, np.ndarray], float] | None = None
    name: str = "shear_stress"

    def __post_init__(self) -> None:
        from rheoframe.validation import real

        object.__setattr__(self, "level", real("level", self.level))
        if self.direction not in (-1, 0, 1):
            raise ValueError(f"direction = {self.direction!r} must be 1 (up), -1 (down) or 0")

    def g(self, system, c: np.ndarray) -> Callable[[float, np.ndarray], float]:
        """``g(clock, y) - level`` for ``system`` and parameter vector ``c``."""
        if self.function is None:
            return lambda s, y: system.shear_stress(np.ascontiguousarray(y), c) - self.level
        function = self.function
        return lambda s, y: float(function(s, y)) - self.level

    def crossed(self, g0: float, g1: float) -> bool:
        """Whether ``g`` went from ``g0`` to ``g1`` through 0 in this event's direction."""
        up = g0 < 0.0 <= g1
        down = g0 > 0.0 >= g1
        return up if self.direction == 1 else down if self.direction == -1 else up or down


def _events(event) -> tuple[Event, ...]:
    if event is None:
        return ()
    if isinstance(event, Event):
        return (event,)
    events = tuple(event)
    if not all(isinstance(e, Event) for e in events):
        raise TypeError(f"events must be Event objects, got {event!r}")
    return events


def _stats(**counts) -> dict:
    return {k: (None if counts.get(k) is None else int(counts[k])) for k in STATISTICS}


@dataclass
class Solution:
    """States at the output clock values and what it cost.

    Attributes
    ----------
    y : ndarray, shape (n, m)
        Integrated unknowns at the outputs (nan past a terminal event).
    stats : dict
        The :data:`STATISTICS` keys: ``steps``, ``rejected``, ``rhs_evaluations``,
        ``jacobian_evaluations``, ``lu_decompositions`` (``None`` where not counted).
    events : tuple of float
        Clock value of each event's first crossing, in the order given, or nan.
    """

    y: np.ndarray
    stats: dict = field(default_factory=dict)
    events: tuple = ()

    @property
    def event(self) -> float:
        """Clock value of the first event's crossing, or nan."""
        return self.events[0] if self.events else np.nan


class Solver(ABC):
    """The solver contract: integrate a compiled system and report what it cost.

    Subclasses are frozen dataclasses of their settings (validated on construction) and
    implement :meth:`solve` and :meth:`describe`.
    """

    #: The longest step (clock units), where the solver has that setting (a field of the
    #: subclass); ``None``: it has not, and :meth:`bounded` must be overridden.
    max_step: float | None = None

    @abstractmethod
    def solve(self, system, y0: np.ndarray, c: np.ndarray, s_out: np.ndarray,
              event: Event | Sequence[Event] | None = None, jumps=None) -> Solution:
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
        event : Event or sequence of Event, optional
            Crossings to locate (:attr:`Solution.events`); the earliest terminal one stops
            the integration.
        jumps : array_like, optional
            Clock values (increasing) where the right-hand side has a kink (e.g. ``|gd|`` in
            oscillatory shear); the solver must not step across one.

        Raises
        ------
        SolverError
            If the integration fails; the message names the clock reached.
        """

    @abstractmethod
    def describe(self) -> dict:
        """Name and tolerances as plain data (recorded in ``Response.info["solver"]``)."""

    def bounded(self, max_step: float) -> Solver:
        """A copy of the solver that also takes no step longer than ``max_step`` (clock units).

        The integration layer bounds the step in stretching flows, where an L-stable method
        taking a long step would damp an exponentially growing mode to zero instead of
        following it.  The default replaces a ``max_step`` setting; a solver without one
        must override this.

        Raises
        ------
        TypeError
            If the solver has no ``max_step`` setting and does not override this method.
        """
        if self.max_step is None:
            raise TypeError(f"{type(self).__name__} cannot bound its step (no max_step "
                            f"setting): stretching flows need it; override Solver.bounded")
        if not max_step > 0:
            raise ValueError(f"max_step must be > 0, got {max_step!r}")
        if max_step >= self.max_step:
            return self
        bounded = copy(self)           # settings already validated; max_step stays > 0
        bounded.__dict__.pop("_memo", None)     # derived from the old max_step
        object.__setattr__(bounded, "max_step", float(max_step))
        return bounded


def check_solver(solver) -> None:
    """``TypeError`` unless ``solver`` is ``None`` or a :class:`Solver`."""
    if solver is not None and not isinstance(solver, Solver):
        raise TypeError(f"solver must be a rheoframe Solver (rheoframe.Rosenbrock(), "
                        f"rheoframe.solvers.Radau(), rheoframe.solvers.Auto(), "
                        f"rheoframe.Scipy(), rheoframe.Odeint()) or None, got {solver!r}")


def _atol_vector(atol, labels) -> np.ndarray:
    """Per-unknown absolute tolerances from a float or a ``{label: value}`` mapping."""
    if isinstance(atol, dict):
        unknown = set(atol) - set(labels)
        if unknown:
            raise ValueError(f"atol names unknown variables {sorted(unknown)}; "
                             f"variables are {labels}")
        default = atol.get("default", 1e-14)
        return np.array([float(atol.get(k, default)) for k in labels])  # type: ignore[arg-type]
    return np.full(len(labels), float(atol))


def _jump_vector(jumps) -> np.ndarray:
    """Kinks of the right-hand side as a contiguous float array (empty if none)."""
    return np.ascontiguousarray([] if jumps is None else jumps, dtype=float)


def _check_tolerances(rtol: float, atol) -> None:
    real("rtol", rtol, 0.0, 1.0)
    if isinstance(atol, dict):
        for key, value in atol.items():
            real(f"atol[{key!r}]", value, 0.0, closed="lower")
    else:
        real("atol", atol, 0.0, closed="lower")


_AT_LEAST_ONE = Integer(1)


def _check_compiled(solver) -> None:
    """The settings the compiled solvers share (:class:`Rosenbrock`, :class:`Radau`)."""
    _check_tolerances(solver.rtol, solver.atol)
    real("scale_floor", solver.scale_floor, 0.0, 1.0, closed="both")
    _AT_LEAST_ONE("max_steps", solver.max_steps)
    real("max_step", solver.max_step, 0.0, allow_inf=True)
    if solver.first_step is not None:
        real("first_step", solver.first_step, 0.0)


def _memo(solver) -> dict:
    """A frozen solver's own table of what it derives from its settings alone (the chosen
    method, its description, the kernel's setting tuples per variable labels); a copy made
    by :func:`dataclasses.replace` or :meth:`Solver.bounded` starts a fresh one.
    """
    memo = solver.__dict__.get("_memo")
    if memo is None:
        memo = {}
        object.__setattr__(solver, "_memo", memo)
    return memo


@dataclass(frozen=True)
class Rosenbrock(Solver):
    """Compiled Rosenbrock integrator: RODAS5 (what the default :class:`Auto` runs at its
    default tolerance), RODAS4 or RODAS5P.

    Parameters
    ----------
    method : {"RODAS5", "RODAS4", "RODAS5P"}
        RODAS5 (order 5, fourth-order dense output), RODAS4 (order 4, third-order) or
        RODAS5P (Steinebach's Rodas5P: order 5 that does not drop on stiff components of
        Prothero-Robinson type, fourth-order dense output); see
        :mod:`rheoframe.solvers.rosenbrock`.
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
        if self.method not in ROSENBROCK_METHODS:
            raise ValueError(f"method must be one of {ROSENBROCK_METHODS}, got "
                             f"{self.method!r}")
        _check_compiled(self)

    def _kernel(self, system, y0, c, s_out, event: Event | None = None, jumps=None):
        """One run of the compiled kernel: ``(Y, stats array, located event or nan)``;
        ``jumps`` (clock values, increasing) are kinks of the right-hand side that every
        step lands on.
        """
        from rheoframe.solvers import rosenbrock as rb

        Y = np.empty((s_out.size, y0.size))
        stats = np.zeros(4, dtype=np.int64)
        result = np.zeros(2)
        settings = _memo(self).get(system.key)
        if settings is None:
            tolerances = rb.Tolerances(float(self.rtol), _atol_vector(self.atol, system._labels),
                                       float(self.scale_floor))
            controller = rb.Controller(float(self.first_step or 0.0), float(self.max_step),
                                       self.max_steps)
            settings = (tuple(rb.METHODS[self.method]), tuple(tolerances), tuple(controller))
            _memo(self)[system.key] = settings
        status = system.rosenbrock(*settings, y0, c, s_out, system.lower_bounds,
                                   _jump_vector(jumps),
                                   0 if event is None else 1 + event.terminal,
                                   0.0 if event is None else float(event.level), Y, stats,
                                   result)
        if status != 0:
            raise SolverError(f"{self.method} failed ({rb.STATUS[status]}) at clock "
                              f"{result[0]:.6g} of {s_out[-1]:.6g}")
        return Y, stats, result[1]

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        """Integrate in the compiled kernel (see :meth:`Solver.solve`), landing on ``jumps``."""
        Y, counts, locations = _compiled_solve(self, system, y0, c, s_out, event, jumps)
        steps, rejected, nf, nj = counts.tolist()
        return Solution(Y, _stats(steps=steps, rejected=rejected, rhs_evaluations=nf,
                                  jacobian_evaluations=nj, lu_decompositions=steps + rejected),
                        locations)

    def describe(self) -> dict:
        """Method, tolerances and scale floor as plain data."""
        return {"name": self.method, "rtol": self.rtol, "atol": self.atol,
                "scale_floor": self.scale_floor}


@dataclass(frozen=True)
class Radau(Solver):
    """Compiled Radau IIA of order 5 (RADAU5's design): for tight tolerances.

    Simplified Newton on the transformed real and complex systems, with the Jacobian and
    both LU factorisations kept across steps while Newton converges; Gustafsson's
    predictive step control; collocation dense output (see :mod:`rheoframe.solvers.radau`).
    Stiffly accurate with stage order 3: no order drop on stiff components beyond it.

    Parameters
    ----------
    rtol : float
        Relative tolerance of the embedded (order 3) error estimate.
    atol : float or dict
        Absolute tolerance, per variable label if a dict (default 0: none).
    scale_floor : float
        The error measure of :class:`Rosenbrock` (relative to each unknown's own scale).
    max_steps : int
        Step limit before a :class:`SolverError`.
    first_step, max_step : float
        Initial step (default: automatic) and largest step, in the integration clock.
    """

    rtol: float = 1e-7
    atol: float | dict = 0.0
    scale_floor: float = 1e-7
    max_steps: int = 1_000_000
    first_step: float | None = None
    max_step: float = np.inf

    def __post_init__(self) -> None:
        _check_compiled(self)

    def _kernel(self, system, y0, c, s_out, event: Event | None = None, jumps=None):
        """One run of the compiled kernel: ``(Y, stats array (5), located event or nan)``."""
        from rheoframe.solvers import radau
        from rheoframe.solvers.rosenbrock import STATUS, Controller, Tolerances

        Y = np.empty((s_out.size, y0.size))
        stats = np.zeros(5, dtype=np.int64)
        result = np.zeros(2)
        settings = _memo(self).get(system.key)
        if settings is None:
            tolerances = Tolerances(float(self.rtol), _atol_vector(self.atol, system._labels),
                                    float(self.scale_floor))
            controller = Controller(float(self.first_step or 0.0), float(self.max_step),
                                    self.max_steps, 0.9, 0.2, 8.0, 0.25)
            newton = radau.Newton(radau.newton_tolerance(float(self.rtol)))
            settings = (tuple(tolerances), tuple(controller), tuple(newton))
            _memo(self)[system.key] = settings
        status = system.radau(*settings, y0, c, s_out, system.lower_bounds, _jump_vector(jumps),
                              0 if event is None else 1 + event.terminal,
                              0.0 if event is None else float(event.level), Y, stats, result)
        if status != 0:
            raise SolverError(f"Radau failed ({STATUS[status]}) at clock {result[0]:.6g} of "
                              f"{s_out[-1]:.6g}")
        return Y, stats, result[1]

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        """Integrate in the compiled kernel (see :meth:`Solver.solve`), landing on ``jumps``."""
        Y, counts, locations = _compiled_solve(self, system, y0, c, s_out, event, jumps)
        steps, rejected, nf, nj, nlu = counts.tolist()
        return Solution(Y, _stats(steps=steps, rejected=rejected, rhs_evaluations=nf,
                                  jacobian_evaluations=nj, lu_decompositions=nlu), locations)

    def describe(self) -> dict:
        """Method, tolerances and scale floor as plain data."""
        return {"name": "RADAU5", "rtol": self.rtol, "atol": self.atol,
                "scale_floor": self.scale_floor}


@dataclass(frozen=True)
class DOP853(Solver):
    """Compiled DOP853 (Dormand & Prince, explicit, order 8, dense output of order 7): for
    non-stiff problems; what :class:`Auto` runs on flows with kinks (oscillation).

    No Jacobian, no linear algebra: a step costs eleven right-hand sides, a fraction of a
    Rosenbrock step.  On a stiff problem its steps are held at the edge of its stability
    region instead; Hairer's stiffness test detects that (15 such steps) and the solve
    raises :class:`StiffnessError` (see :mod:`rheoframe.solvers.dop853`).

    Parameters
    ----------
    rtol, atol, scale_floor, max_steps, first_step, max_step
        As :class:`Rosenbrock`.
    """

    rtol: float = 1e-7
    atol: float | dict = 0.0
    scale_floor: float = 1e-7
    max_steps: int = 1_000_000
    first_step: float | None = None
    max_step: float = np.inf

    def __post_init__(self) -> None:
        _check_compiled(self)

    def _kernel(self, system, y0, c, s_out, event: Event | None = None, jumps=None):
        """One run of the compiled kernel: ``(Y, stats array, located event or nan)``."""
        from rheoframe.solvers.dop853 import STIFF
        from rheoframe.solvers.rosenbrock import STATUS, Controller, Tolerances

        Y = np.empty((s_out.size, y0.size))
        stats = np.zeros(4, dtype=np.int64)
        result = np.zeros(2)
        settings = _memo(self).get(system.key)
        if settings is None:
            tolerances = Tolerances(float(self.rtol), _atol_vector(self.atol, system._labels),
                                    float(self.scale_floor))
            controller = Controller(float(self.first_step or 0.0), float(self.max_step),
                                    self.max_steps, 0.9, 0.333, 6.0, 0.25)
            settings = (tuple(tolerances), tuple(controller))
            _memo(self)[system.key] = settings
        status = system.dop853(*settings, y0, c, s_out, system.lower_bounds,
                               _jump_vector(jumps), 0 if event is None else 1 + event.terminal,
                               0.0 if event is None else float(event.level), Y, stats, result)
        if status == STIFF:
            raise StiffnessError(f"DOP853 found the problem stiff at clock {result[0]:.6g} "
                                 f"of {s_out[-1]:.6g} ({stats[3]} steps at its stability "
                                 f"limit): use an implicit solver or Auto",
                                 _stats(steps=stats[0], rejected=stats[1],
                                        rhs_evaluations=stats[2], jacobian_evaluations=0,
                                        lu_decompositions=0))
        if status != 0:
            raise SolverError(f"DOP853 failed ({STATUS[status]}) at clock {result[0]:.6g} of "
                              f"{s_out[-1]:.6g}")
        return Y, stats, result[1]

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        """Integrate in the compiled kernel (see :meth:`Solver.solve`), landing on ``jumps``;
        :class:`StiffnessError` if the problem is stiff.
        """
        Y, counts, locations = _compiled_solve(self, system, y0, c, s_out, event, jumps)
        steps, rejected, nf, _ = counts.tolist()
        return Solution(Y, _stats(steps=steps, rejected=rejected, rhs_evaluations=nf,
                                  jacobian_evaluations=0, lu_decompositions=0), locations)

    def describe(self) -> dict:
        """Method, tolerances and scale floor as plain data."""
        return {"name": "DOP853", "rtol": self.rtol, "atol": self.atol,
                "scale_floor": self.scale_floor}


#: :class:`Auto` takes :class:`Radau` for ``rtol`` below this on a problem without kinks.
RADAU_BELOW = 1e-8
#: :class:`Auto` runs :class:`DOP853` at this fraction of its ``rtol``: on the oscillation
#: of ``benchmarks/peers.py`` DOP853's error is 3-6 times its ``rtol`` and RODAS5's 0.5-1.6
#: times (rtol 1e-5 .. 1e-10): at a fiftieth of the ``rtol`` asked for, its answer is no
#: less accurate than RODAS5's at that ``rtol`` (2.7-21x more accurate at 1e-9 .. 1e-5)
#: and still the faster one.
DOP853_RTOL = 0.02


@dataclass(frozen=True)
class Auto(Solver):
    """The compiled method measured fastest for the tolerance and the problem.

    On a right-hand side without kinks (constant rate: startups, flow curves; stiff, the
    perimeter relaxing thousands of times faster than the strain clock): :class:`Radau`
    for ``rtol < RADAU_BELOW``, where RODAS5's order drops on the stiff perimeter equation
    and Radau's does not, RODAS5 (:class:`Rosenbrock`) at looser tolerances.  On flows with
    kinks (oscillation, time clock, usually not stiff): :class:`DOP853` at ``DOP853_RTOL *
    rtol``, an explicit method 1.7-2.2x faster than RODAS5 at equal error there and no
    less accurate at equal ``rtol``; where its stiffness test fires, the integration is
    redone with RODAS5 at ``rtol`` from the start (the statistics count both runs).
    Measured crossovers: ``benchmarks/solver_crossovers.py``, ``docs/solver_choice.md``.

    Parameters
    ----------
    rtol : float
        Relative tolerance.
    atol : float or dict
        Absolute tolerance, per variable label if a dict (default 0: none).
    max_step : float
        Largest step in the integration clock (set by :meth:`Solver.bounded`).
    """

    rtol: float = 1e-7
    atol: float | dict = 0.0
    max_step: float = np.inf

    def __post_init__(self) -> None:
        from rheoframe.validation import Real

        _check_tolerances(self.rtol, self.atol)
        Real(0.0, allow_inf=True)("max_step", self.max_step)

    def choose(self, jumps=None) -> Solver:
        """The solver for a problem whose right-hand side has kinks at ``jumps`` (clock
        values; ``None`` or empty: none).
        """
        smooth = jumps is None or len(jumps) == 0
        memo = _memo(self)
        chosen = memo.get(smooth)
        if chosen is None:
            if self.rtol < RADAU_BELOW and smooth:
                chosen = Radau(rtol=self.rtol, atol=self.atol, max_step=self.max_step)
            elif smooth:
                chosen = self.stiff_choice()
            else:
                chosen = DOP853(rtol=DOP853_RTOL * self.rtol, atol=self.atol,
                                max_step=self.max_step)
            memo[smooth] = chosen
        return chosen

    def stiff_choice(self) -> Solver:
        """The implicit solver taken where :class:`DOP853` finds a problem with kinks stiff
        (RODAS5), and on problems without kinks at ``rtol >= RADAU_BELOW``.
        """
        memo = _memo(self)
        if "stiff" not in memo:
            memo["stiff"] = Rosenbrock("RODAS5", rtol=self.rtol, atol=self.atol,
                                       max_step=self.max_step)
        return memo["stiff"]

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        """Integrate with :meth:`choose`'s solver (see :meth:`Solver.solve`); where
        :class:`DOP853` stops on a stiff problem, again from the start with
        :meth:`stiff_choice`, the statistics adding both runs.
        """
        chosen = self.choose(jumps)
        try:
            return chosen.solve(system, y0, c, s_out, event, jumps)
        except StiffnessError as exc:
            sol = self.stiff_choice().solve(system, y0, c, s_out, event, jumps)
            sol.stats = {k: None if v is None else v + exc.stats.get(k, 0)
                         for k, v in sol.stats.items()}
            return sol

    def describe(self) -> dict:
        """Tolerances and the method taken without and with kinks (and where the one with
        kinks finds the problem stiff), as plain data.
        """
        memo = _memo(self)
        if "describe" not in memo:
            memo["describe"] = {"name": "auto", "rtol": self.rtol, "atol": self.atol,
                                "smooth": self.choose().describe()["name"],
                                "kinks": self.choose([0.0]).describe()["name"],
                                "kinks_if_stiff": self.stiff_choice().describe()["name"]}
        return dict(memo["describe"])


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


SCIPY_METHODS = ("Radau", "BDF", "LSODA", "DOP853", "RK45", "RK23")
#: The tableaus of :class:`Rosenbrock` (the keys of ``rosenbrock.METHODS``, named here so
#: that making a solver imports no numba).
ROSENBROCK_METHODS = ("RODAS5", "RODAS4", "RODAS5P")


@dataclass(frozen=True)
class Scipy(Solver):
    """:func:`scipy.integrate.solve_ivp` (the reference), with the analytic Jacobian.

    Parameters
    ----------
    method : str
        ``"Radau"`` (default), ``"BDF"``, ``"LSODA"`` (implicit, given the Jacobian), or the
        explicit ``"DOP853"``, ``"RK45"``, ``"RK23"``.
    rtol, atol
        Tolerances (default: the tight reference ``rtol = 1e-12``).
    """

    method: str = "Radau"
    rtol: float = 1e-12
    atol: float | dict = 1e-20
    max_step: float = np.inf

    def __post_init__(self) -> None:
        if self.method not in SCIPY_METHODS:
            raise ValueError(f"method must be one of {SCIPY_METHODS}, got {self.method!r}")
        from rheoframe.validation import Real

        _check_tolerances(self.rtol, self.atol)
        Real(0.0, allow_inf=True)("max_step", self.max_step)

    def integrate(self, fun: Callable, y0: np.ndarray, s_out: np.ndarray, *,
                  jac: Callable | None = None, atol: np.ndarray | None = None,
                  events: Sequence[tuple[Callable, Event]] = (), jumps=None) -> Solution:
        """Integrate any ``y' = fun(s, y)`` from ``y0`` at ``s_out[0]``.

        Parameters
        ----------
        fun, jac : callable
            ``fun(s, y) -> (m,)`` and optionally ``jac(s, y) -> (m, m)``.
        y0 : ndarray, shape (m,)
        s_out : ndarray, shape (n,)
            Increasing output clock values.
        atol : ndarray, shape (m,), optional
            Absolute tolerances per unknown (default: this solver's ``atol``, a float).
        events : sequence of (g, Event)
            ``g(s, y)`` (already shifted by the level) with the event it locates.
        jumps : array_like, optional
            Kinks of the right-hand side: the span is split there, so no ``solve_ivp`` call
            straddles one.

        Raises
        ------
        SolverError
            If ``solve_ivp`` fails; the message names the method and the clock reached.
        """
        from scipy.integrate import solve_ivp

        handlers = []
        for g, event in events:
            def handler(s, y, g=g):
                return g(s, y)
            handler.direction = float(event.direction)  # type: ignore[attr-defined]
            handler.terminal = event.terminal  # type: ignore[attr-defined]
            handlers.append(handler)
        options = {"jac": jac} if jac is not None and self.method in ("Radau", "BDF",
                                                                       "LSODA") else {}
        tol = float(self.atol) if atol is None else atol  # type: ignore[arg-type]
        inner = _jump_vector(jumps)
        inner = inner[(inner > s_out[0]) & (inner < s_out[-1])]
        edges = np.concatenate([[s_out[0]], inner, [s_out[-1]]])
        y = np.full((s_out.size, y0.size), np.nan)
        located = [np.nan] * len(handlers)
        counts = {"nfev": 0, "njev": 0, "nlu": 0}
        state = np.asarray(y0, dtype=float)
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            inside = (s_out >= a) & ((s_out < b) | (b == s_out[-1]))
            wanted = s_out[inside]
            # Only the span's ends wanted: no dense output (solve_ivp's own steps end on b).
            t_eval = None if np.all((wanted == a) | (wanted == b)) else np.union1d(wanted, [a, b])
            sol = solve_ivp(fun, (a, b), state, method=self.method, t_eval=t_eval,
                            rtol=self.rtol, atol=tol, events=handlers or None,
                            max_step=self.max_step, **options)
            if not sol.success:
                raise SolverError(f"solve_ivp {self.method} failed at clock {sol.t[-1]:.6g} "
                                  f"of {s_out[-1]:.6g}: {sol.message}")
            for key in counts:
                counts[key] += int(getattr(sol, key))
            keep = np.isin(sol.t, wanted)
            y[np.searchsorted(s_out, sol.t[keep])] = sol.y.T[keep]
            for k, found in enumerate(sol.t_events or []):
                if np.isnan(located[k]) and found.size:
                    located[k] = float(found[0])
            if sol.status == 1:                 # a terminal event stopped it
                break
            state = sol.y[:, -1]
        return Solution(y, _stats(rhs_evaluations=counts["nfev"],
                                  jacobian_evaluations=counts["njev"],
                                  lu_decompositions=counts["nlu"]), tuple(located))

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        """Integrate with :func:`scipy.integrate.solve_ivp` (see :meth:`Solver.solve`)."""
        fn = _Counted(system, c)
        events = _events(event)
        sol = self.integrate(fn.f, y0, s_out, jac=fn.jac,
                             atol=_atol_vector(self.atol, system.labels()),
                             events=[(e.g(system, c), e) for e in events], jumps=jumps)
        sol.stats.update(rhs_evaluations=fn.nf, jacobian_evaluations=fn.nj)
        return sol

    def describe(self) -> dict:
        """Method and tolerances as plain data."""
        return {"name": f"solve_ivp-{self.method}", "rtol": self.rtol, "atol": self.atol}


@dataclass(frozen=True)
class Odeint(Solver):
    """:func:`scipy.integrate.odeint` (LSODA, Fortran) with the analytic Jacobian."""

    rtol: float = 1e-10
    atol: float | dict = 1e-20
    max_step: float = np.inf

    def __post_init__(self) -> None:
        from rheoframe.validation import Real

        _check_tolerances(self.rtol, self.atol)
        Real(0.0, allow_inf=True)("max_step", self.max_step)

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        """Integrate; ``jumps`` (kinks of the right-hand side) are odeint's ``tcrit``."""
        from scipy.integrate import odeint

        if _events(event):
            raise ValueError("Odeint does not locate events; use Rosenbrock or Scipy")
        fn = _Counted(system, c)
        y, info = odeint(fn.f, y0, s_out, Dfun=fn.jac, tfirst=True, rtol=self.rtol,
                         atol=_atol_vector(self.atol, system.labels()), full_output=True,
                         mxstep=1_000_000, tcrit=None if jumps is None else _jump_vector(jumps),
                         hmax=0.0 if np.isinf(self.max_step) else self.max_step)
        if info["message"] != "Integration successful.":
            raise SolverError(f"odeint failed: {info['message']}")
        return Solution(y, _stats(steps=info["nst"][-1], rhs_evaluations=fn.nf,
                                  jacobian_evaluations=fn.nj))

    def describe(self) -> dict:
        """Method and tolerances as plain data."""
        return {"name": "odeint", "rtol": self.rtol, "atol": self.atol}


def _compiled_solve(solver, system, y0, c, s_out, event, jumps):
    """One kernel run of a compiled solver (``solver._kernel``) and its events:
    ``(Y, counts, locations)``.  The upward shear-stress crossing is located inside the
    kernel, any other event by :func:`_locate`, whose re-integrations add to ``counts``.
    """
    events = _events(event)
    s_out = np.ascontiguousarray(s_out, dtype=float)
    native = len(events) == 1 and events[0].function is None and events[0].direction == 1
    Y, counts, located = solver._kernel(system, y0, c, s_out, events[0] if native else None,
                                        jumps)
    counts = counts.copy()
    if native:
        return Y, counts, (float(located),)
    if not events:
        return Y, counts, ()
    locations, extra = _locate(solver, system, c, s_out, Y, events, jumps, counts.size)
    return Y, counts + extra, locations


def _locate(solver, system, c, s_out, Y, events, jumps=None, n_counts=4):
    """First crossing of each event, bracketed between outputs and refined by Brent's method
    on re-integrations from the output before it; outputs past the earliest terminal event
    become nan.  Returns the locations and the extra kernel work (``n_counts`` counts).
    """
    from scipy.optimize import brentq

    extra = np.zeros(n_counts, dtype=np.int64)
    locations = []
    for event in events:
        g = event.g(system, c)
        values = np.array([g(s, y) for s, y in zip(s_out, Y, strict=True)])
        hits = [i for i in range(s_out.size - 1) if event.crossed(values[i], values[i + 1])]
        if not hits:
            locations.append(np.nan)
            continue
        i = hits[0]

        def along(s, i=i, g=g, values=values):
            if s == s_out[i]:
                return values[i]
            y, counts, _ = solver._kernel(system, Y[i], c, np.array([s_out[i], s]), None,
                                          jumps)
            extra[:] += counts
            return g(s, y[-1])

        if values[i + 1] == 0.0:
            locations.append(float(s_out[i + 1]))
            continue
        span = s_out[i + 1] - s_out[i]
        locations.append(float(brentq(along, s_out[i], s_out[i + 1], xtol=1e-14 * span,
                                      rtol=4 * np.finfo(float).eps)))
    stops = [at for at, e in zip(locations, events, strict=True) if e.terminal and at == at]
    if stops:
        stop = min(stops)
        Y[s_out > stop] = np.nan
        locations = [at if at <= stop else np.nan for at in locations]
    return tuple(locations), extra


#: The solver of every integration not given one: RODAS5 at ``rtol = 1e-7`` (:class:`Auto`).
DEFAULT = Auto()
