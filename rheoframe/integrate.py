"""From a model, a flow and output times to a :class:`~rheoframe.response.Response`.

The integrated unknowns are those of the derived system: ``p - p0``, the unpruned tensor
components and, at constant rate ``> 0``, ``a / rate`` against strain ``s = rate t``; at
zero, negative or harmonic rates the clock is time (and time itself a state for harmonic
rates).  This module maps the physical initial state onto the unknowns and the solution
back onto the named fields.
"""

from __future__ import annotations

import numpy as np

from .codegen import compiled_system, parameter_vector
from .flow import Flow, FlowHistory
from .response import Response
from .solvers import DEFAULT, Event, SolverError
from .unknowns import COMPONENTS as _COMPONENTS

__all__ = ["integrate", "integrate_history", "initial_state", "system_for", "check_times",
           "to_unknowns", "to_fields"]


def check_times(times) -> np.ndarray:
    """``times`` as a contiguous float array; ``ValueError`` unless 1-D, finite, ``>= 0`` and
    strictly increasing."""
    t = np.ascontiguousarray(times, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"times must be a non-empty 1-D array, got shape {t.shape}")
    if not (np.isfinite(t).all() and t[0] >= 0 and (t[1:] > t[:-1]).all()):
        raise ValueError("times must be finite, start at >= 0 and increase strictly")
    return t


def initial_state(model, initial: dict | None) -> dict:
    """The model's rest state updated with ``initial``, validated (the validated rest state
    of an immutable model is computed once)."""
    if not initial:
        cached = model.__dict__.get("_rest_state")
        if cached is None:
            cached = _validated(model, dict(model.rest_state()))
            model.__dict__["_rest_state"] = cached
        return cached
    return _validated(model, {**model.rest_state(), **initial})


def _validated(model, state: dict) -> dict:
    rest = model.rest_state()
    unknown = set(state) - set(rest)
    if unknown:
        raise ValueError(f"initial names unknown fields {sorted(unknown)}; "
                         f"fields are {sorted(rest)}")
    state = {k: np.asarray(v, dtype=float) for k, v in state.items()}
    for name, spec in type(model)._field_specs.items():
        if spec.rank == 2:
            v = state[name]
            if v.shape != (2, 2) or v[0, 1] != v[1, 0]:
                raise ValueError(f"initial {name} must be a symmetric 2x2 array")
        elif state[name].shape != ():
            raise ValueError(f"initial {name} must be a scalar")
        if not np.all(np.isfinite(state[name])):
            raise ValueError(f"initial {name} must be finite")
    model.check_initial({k: (float(v) if v.ndim == 0 else v) for k, v in state.items()})
    return state


def clock_for(flow: Flow) -> str:
    """``"strain"`` for a constant rate ``> 0``, else ``"time"``."""
    return "strain" if flow.frequency is None and flow.rate > 0 else "time"


def system_for(model, flow: Flow, state: dict, clock: str | None = None):
    """The compiled system for ``model`` under ``flow`` from ``state`` (prunes zeros)."""
    clock = clock or clock_for(flow)
    waveform = "constant" if flow.frequency is None else "harmonic"
    rest = state is model.__dict__.get("_rest_state")
    memo = model.__dict__.setdefault("_systems", {}) if rest else {}
    key = (flow.shape, clock, waveform)
    if key not in memo:
        zero = frozenset(
            f"{name}_{comp}" for name, spec in type(model)._field_specs.items()
            if spec.rank == 2 for comp, (i, j) in _COMPONENTS.items()
            if state[name][i, j] == 0.0)
        memo[key] = compiled_system(type(model), flow, clock, zero, waveform)
    return memo[key]


def to_unknowns(system, state: dict, parameters: dict, rate: float,
                time: float = 0.0) -> np.ndarray:
    """The unknowns ``y`` (shape ``(m,)``) of ``system`` for a physical ``state``."""
    y0 = np.empty(system.size)
    for k, v in enumerate(system.variables):
        if v["field"] == "time":
            y0[k] = time
            continue
        value = state[v["field"]]
        if v["component"] is not None:
            y0[k] = value[_COMPONENTS[v["component"]]]
        else:
            ref = parameters[v["reference"]] if v["reference"] else 0.0
            y0[k] = (float(value) - ref) / rate ** v["rate_power"]
    return y0


def to_fields(model, system, Y: np.ndarray, parameters: dict, rate: float) -> dict:
    """Named fields (scalars ``(n,)``, tensors ``(n, 2, 2)``) from unknowns ``Y`` ``(n, m)``."""
    n = Y.shape[0]
    fields = {}
    for name, spec in type(model)._field_specs.items():
        fields[name] = np.zeros((n, 2, 2)) if spec.rank == 2 else np.zeros(n)
    for k, v in enumerate(system.variables):
        if v["field"] == "time":
            continue
        if v["component"] is not None:
            fields[v["field"]][:, _COMPONENTS[v["component"]][0],
                               _COMPONENTS[v["component"]][1]] = Y[:, k]
        else:
            ref = parameters[v["reference"]] if v["reference"] else 0.0
            fields[v["field"]] = ref + rate ** v["rate_power"] * Y[:, k]
    for name, spec in type(model)._field_specs.items():
        if spec.rank == 2:
            fields[name][:, 1, 0] = fields[name][:, 0, 1]
    return fields


def integrate(model, flow: Flow, times, *, solver=None, initial=None, events=None,
              stop_at_event: bool = False, start: float = 0.0) -> Response:
    """Integrate ``model`` under ``flow`` (see :meth:`ConstitutiveModel.respond`) from the
    state ``initial`` at time ``start <= times[0]``."""
    times = check_times(times)
    if not start <= times[0]:
        raise ValueError(f"times must start at or after {start:g}, got {times[0]:g}")
    grid = times if times[0] == start else np.concatenate([[start], times])
    solver = DEFAULT if solver is None else solver
    event = None
    if events:
        unknown = set(events) - {"shear_stress"}
        if unknown:
            raise ValueError(f"unknown events {sorted(unknown)}; supported: ['shear_stress']")
        event = Event(float(events["shear_stress"]), bool(stop_at_event))
    state = initial_state(model, initial)
    system = system_for(model, flow, state)
    params = model.parameters
    c = parameter_vector(system, params, flow)
    y0 = to_unknowns(system, state, params, flow.rate, start)
    clock = grid * flow.rate if system.clock == "strain" else grid
    try:
        sol = solver.solve(system, y0, c, clock, event, jumps=flow.kinks(grid[0], grid[-1]))
    except SolverError as exc:
        raise SolverError(f"{model!r} under {flow.kind} at rate {flow.rate:g}: {exc}") from None
    if grid is not times:                  # drop the start, which was not asked for
        sol.y = sol.y[1:]
    stress = np.empty((times.size, 2, 2))
    system.stress_history(np.ascontiguousarray(sol.y), c, stress)
    info = {"solver": solver.describe(), "stats": sol.stats, "clock": system.clock,
            "variables": system.labels(),
            "pruned": [f"{v['field']}_{v['component']}" for v in system.pruned]}
    if event is not None:
        at = sol.event / flow.rate if system.clock == "strain" else sol.event
        info["events"] = {"shear_stress": {"level": event.level, "time": float(at),
                                           "strain": float(flow.strain(at)),
                                           "terminal": event.terminal}}
    return Response(stress=stress, fields=to_fields(model, system, sol.y, params, flow.rate),
                    parameters=params, model=type(model).__name__, flow=flow.to_dict(),
                    info=info, time=times, strain=flow.strain(times))


def integrate_history(model, history: FlowHistory, times, *, solver=None,
                      initial=None) -> Response:
    """Integrate ``model`` through the segments of a :class:`~rheoframe.flow.FlowHistory`,
    each from the state the previous one left; outputs at ``times`` (from ``t = 0``)."""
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
