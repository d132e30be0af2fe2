"""Events a user asks a run to locate: any field or expression crossing a level.

A :class:`Crossing` names what crosses (a field component, a stress column, the strain or the
time, or a function of the state and the stress), the level, the direction and whether the
run stops there.  :func:`solver_events` turns crossings into the solver layer's
:class:`~rheoframe.solvers.Event` functions of the integrated unknowns, through the
system's state layout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rheoframe.solvers import DIRECTIONS, Event
from rheoframe.validation import Choice, Flag, real

__all__ = ["Crossing", "crossings", "solver_events"]

STRESS_COLUMNS = {"shear_stress": lambda S: S[0, 1],
                  "first_normal_stress_difference": lambda S: S[0, 0] - S[1, 1],
                  "stress_xx": lambda S: S[0, 0], "stress_xy": lambda S: S[0, 1],
                  "stress_yy": lambda S: S[1, 1]}


@dataclass(frozen=True)
class Crossing:
    """The first time ``expression`` crosses ``level``.

    Parameters
    ----------
    expression : str or callable
        A field (``"perimeter"``), a tensor component (``"orientation_xy"``), a stress
        column (``"shear_stress"``, ``"first_normal_stress_difference"``,
        ``"stress_xx"``...), ``"strain"`` or ``"time"``; or ``f(state, stress) -> float``
        of the state by field name and the ``(2, 2)`` stress.
    level : float
        The level crossed (units of the expression).
    direction : {"up", "down", "either"}
        Which crossings count.
    terminal : bool
        Stop the run there (later outputs are nan).
    name : str, optional
        Key in ``Response.info["events"]`` (default: the expression, or the function's
        name).
    """

    expression: str | Callable
    level: float
    direction: str = "up"
    terminal: bool = False
    name: str | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.expression, str) or callable(self.expression)):
            raise TypeError(f"expression must be a field or column name or a callable, "
                            f"got {self.expression!r}")
        object.__setattr__(self, "level", real("level", self.level))
        Choice(tuple(DIRECTIONS))("direction", self.direction)
        Flag()("terminal", self.terminal)
        if self.name is None:
            label = (self.expression if isinstance(self.expression, str)
                     else getattr(self.expression, "__name__", "expression"))
            object.__setattr__(self, "name", label)


def crossings(events, stop_at_event: bool = False) -> tuple[Crossing, ...]:
    """``events`` as crossings: a dict ``{expression: level}`` (upward; terminal with
    ``stop_at_event``), one :class:`Crossing` or a sequence of them.
    """
    if events is None:
        return ()
    if isinstance(events, dict):
        return tuple(Crossing(k, v, "up", bool(stop_at_event)) for k, v in events.items())
    if isinstance(events, Crossing):
        return (events,)
    out = tuple(events)
    if not all(isinstance(e, Crossing) for e in out):
        raise TypeError(f"events must be a dict {{expression: level}} or Crossing objects, "
                        f"got {events!r}")
    return out


def solver_events(found: tuple[Crossing, ...], system, layout, c: np.ndarray,
                  parameters: dict, flow) -> list[Event]:
    """The solver :class:`~rheoframe.solvers.Event` of each crossing for ``system``.

    Raises
    ------
    ValueError
        If an expression names nothing the state or the stress has.
    """
    if not found:
        return []
    names = set(layout.ranks) | {f"{f}_{k}" for f, r in layout.ranks.items() if r == 2
                                 for k in ("xx", "xy", "yy")}
    known = sorted(names | set(STRESS_COLUMNS) | {"strain", "time"})
    out = []

    clock, rate = system.clock, flow.rate

    def time_of(s: float) -> float:
        return s / rate if clock == "strain" else s

    for crossing in found:
        expr = crossing.expression
        if expr == "shear_stress" and crossing.direction == "up":
            out.append(Event(crossing.level, crossing.terminal, 1, None,
                             str(crossing.name)))   # named in __post_init__
            continue
        if isinstance(expr, str) and expr not in known:
            raise ValueError(f"event expression {expr!r} is not a field, component or stress "
                             f"column; known: {known}")

        def function(s, y, expr=expr):
            if expr == "time":
                return time_of(s)
            if expr == "strain":
                return s if clock == "strain" else float(flow.strain(s))
            stress = np.empty((2, 2))
            system.stress(np.ascontiguousarray(y), c, stress)
            if isinstance(expr, str) and expr in STRESS_COLUMNS:
                return STRESS_COLUMNS[expr](stress)
            state = layout.unpack(np.asarray(y), parameters, rate)
            if callable(expr):
                return expr(state, stress)
            if expr in state:
                return state[expr]
            field, comp = expr.rsplit("_", 1)
            return state[field][{"xx": (0, 0), "xy": (0, 1), "yy": (1, 1)}[comp]]

        out.append(Event(crossing.level, crossing.terminal, DIRECTIONS[crossing.direction],
                         function, str(crossing.name)))
    return out
