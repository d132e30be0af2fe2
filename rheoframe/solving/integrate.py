"""From a model, a flow and output times to a :class:`~rheoframe.analysis.response.Response`.

The integrated unknowns are those of the derived system: ``p - p0``, the unpruned tensor
components and, at constant rate ``> 0``, ``a / rate`` against strain ``s = rate t``; at
zero, negative or harmonic rates the clock is time (and time itself a state for harmonic
rates).  The model, the flow and the initial state are bound to the compiled system, its
parameter vector, its :class:`~rheoframe.constitutive.layout.StateLayout` and the initial
unknowns by :func:`rheoframe.solving.bind.bind`.
"""

from __future__ import annotations

import math

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow, FlowHistory
from rheoframe.solvers import DEFAULT, SolverError
from rheoframe.solving.bind import bind
from rheoframe.solving.events import crossings, solver_events

__all__ = ["integrate", "integrate_history", "integrate_over_history", "check_times"]

#: Largest Hencky strain per step in a stretching flow (planar extension): the growing mode
#: ``exp(2 e t)`` of an upper-convected tensor is followed step by step, where an L-stable
#: method's long step would damp it to zero (a finite, wrong state).
MAX_STRETCH = 0.5


def check_times(times) -> np.ndarray:
    """``times`` as a contiguous float array; ``ValueError`` unless 1-D, finite, ``>= 0`` and
    strictly increasing.
    """
    if isinstance(times, str | bytes) or np.asarray(times).dtype.kind not in "iuf":
        raise TypeError(f"times must be a 1-D array of real numbers, got {times!r}")
    t = np.ascontiguousarray(times, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"times must be a non-empty 1-D array, got shape {t.shape}")
    # strictly increasing from t[0] >= 0 to a finite t[-1] leaves no room for nan or inf
    if not (t[0] >= 0 and math.isfinite(t[-1]) and (t[1:] > t[:-1]).all()):
        raise ValueError("times must be finite, start at >= 0 and increase strictly")
    return t


def integrate(model, flow: Flow, times, *, solver=None, initial=None, events=None,
              stop_at_event: bool = False, start: float = 0.0) -> Response:
    """Integrate ``model`` under ``flow`` (see :meth:`ConstitutiveModel.respond`) from the
    state ``initial`` at time ``start <= times[0]``.
    """
    times = check_times(times)
    if not start <= times[0]:
        raise ValueError(f"times must start at or after {start:g}, got {times[0]:g}")
    grid = times if times[0] == start else np.concatenate([[start], times])
    solver = DEFAULT if solver is None else solver
    found = crossings(events, stop_at_event)
    bound = bind(model, flow, initial, time=start)
    system, c, layout = bound.system, bound.constants, bound.layout
    params = model.parameters
    clock = grid * flow.rate if system.clock == "strain" else grid
    targets = solver_events(found, system, layout, c, params, flow)
    stretch = flow.stretch_rate()
    if stretch > 0:         # no step stretches material lines by more than e^MAX_STRETCH
        cap = MAX_STRETCH / stretch
        solver = solver.bounded(cap * abs(flow.rate) if system.clock == "strain" else cap)
    try:
        sol = solver.solve(system, bound.y0, c, clock, targets or None,
                           jumps=flow.kinks(grid[0], grid[-1]))
    except SolverError as exc:
        exc.args = (f"{model!r} under {flow.kind} at rate {flow.rate:g}: {exc}",)
        raise exc from None          # its type and attributes (a StiffnessError's stats) kept
    if grid is not times:                  # drop the start, which was not asked for
        sol.y = sol.y[1:]
    stress = np.empty((times.size, 2, 2))
    system.stress_history(np.ascontiguousarray(sol.y), c, stress)
    info = {"solver": solver.describe(), "stats": sol.stats, "clock": system.clock,
            "variables": system.labels(),
            "pruned": [f"{v['field']}_{v['component']}" for v in system.pruned]}
    if found:
        info["events"] = {}
        for crossing, at in zip(found, sol.events, strict=True):
            time = at / flow.rate if system.clock == "strain" else at
            info["events"][crossing.name] = {
                "level": crossing.level, "direction": crossing.direction,
                "time": float(time), "strain": float(flow.strain(time)),
                "terminal": crossing.terminal}
    return Response(stress=stress, fields=layout.unpack(sol.y, params, flow.rate),
                    parameters=params, model=type(model).__name__, flow=flow.to_dict(),
                    info=info, time=times, strain=flow.strain(times))


def integrate_over_history(model, history: FlowHistory, times, *, solver=None,
                           initial=None, events=None,
                           stop_at_event: bool = False) -> Response:
    """The driver of ``respond`` for a :class:`~rheoframe.flow.FlowHistory`:
    :func:`integrate_history` (events are not located over a history: ``ValueError``;
    ``stop_at_event`` has nothing to stop at).
    """
    if events:
        raise ValueError("events are not supported over a FlowHistory")
    return integrate_history(model, history, times, solver=solver, initial=initial)


def integrate_history(model, history: FlowHistory, times, *, solver=None,
                      initial=None) -> Response:
    """Integrate ``model`` through the segments of a :class:`~rheoframe.flow.FlowHistory`,
    each from the state the previous one left; outputs at ``times`` (from ``t = 0``).
    """
    times = check_times(times)
    state, start, parts, stats = initial, 0.0, [], []
    for flow, end in zip(history.segments, history.ends(), strict=True):
        last = end >= times[-1]
        inside = times[(times >= start) & ((times < end) | last)]
        grid = np.unique(np.concatenate([[start], inside, [min(end, times[-1])]]))
        r = integrate(model, flow, grid, solver=solver, initial=state, start=start)
        keep = np.isin(grid, inside)
        parts.append((r.stress[keep], {k: v[keep] for k, v in r.fields.items()}))
        stats.append(r.info["stats"])
        state = {k: v[-1] for k, v in r.fields.items()}
        start = end
        if last:
            break
    stress = np.concatenate([p[0] for p in parts])
    fields = {k: np.concatenate([p[1][k] for p in parts]) for k in parts[0][1]}
    return Response(stress=stress, fields=fields, parameters=model.parameters,
                    model=type(model).__name__, flow=history.to_dict(),
                    info={"stats": stats, "segments": len(stats)}, time=times,
                    strain=history.strain(times))
