"""A model bound to a flow and a state: the compiled problem every driver starts from.

:func:`bind` is the one way from a continuum model, a :class:`~rheoframe.flow.Flow` and a
physical state to what the numerics need: the validated state (:func:`initial_state`), the
compiled system for that flow and that state's pruning (:func:`system_for`), its parameter
vector (:func:`~rheoframe.constitutive.codegen.parameter_vector`), its
:class:`~rheoframe.constitutive.layout.StateLayout` (:func:`layout_for`) and the initial
unknowns.  The integrator (:mod:`rheoframe.solving.integrate`), the creep driver, the
steady-state search, the linearisation and
:meth:`~rheoframe.constitutive.model.ConstitutiveModel.tangent_modulus` all start here.

Memo tables: :data:`REST_STATES` and :data:`LAYOUTS` (bounded; :mod:`rheoframe.memo` lists
every memo of the core with its key and bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rheoframe.constitutive.codegen import CompiledSystem, compiled_system, parameter_vector
from rheoframe.constitutive.layout import StateLayout
from rheoframe.flow import Flow
from rheoframe.memo import BoundedMemo

__all__ = ["Bound", "bind", "initial_state", "system_for", "layout_for", "to_fields",
           "REST_STATES", "LAYOUTS"]

#: Validated rest states by model (models are immutable and hash by class and values).
REST_STATES = BoundedMemo("validated rest states", 256)
#: State layouts by (model class, compiled system key).
LAYOUTS = BoundedMemo("state layouts", 512)


def initial_state(model, initial: dict | None) -> dict:
    """The model's rest state updated with ``initial``, validated (the validated rest state
    of an immutable model is remembered in :data:`REST_STATES`; treat it as read-only).
    """
    if not initial:
        return REST_STATES.get(model, lambda: _validated(model, dict(model.rest_state())))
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
    zero = frozenset(label for name, label, ij in type(model)._tensor_components
                     if state[name][ij] == 0.0)
    return compiled_system(type(model), flow, clock, zero, waveform)


def layout_for(model_cls: type, system) -> StateLayout:
    """The :class:`~rheoframe.constitutive.layout.StateLayout` of a compiled
    system of ``model_cls``.
    """
    def layout() -> StateLayout:
        specs = model_cls._field_specs  # type: ignore[attr-defined]
        return StateLayout.of(system.variables, {name: spec.rank for name, spec in specs.items()})

    return LAYOUTS.get((model_cls, system.key), layout)


def to_fields(model, system, Y: np.ndarray, parameters: dict, rate: float) -> dict:
    """Named fields (scalars ``(n,)``, tensors ``(n, 2, 2)``) from unknowns ``Y`` ``(n, m)``."""
    return layout_for(type(model), system).unpack(Y, parameters, rate)


@dataclass(frozen=True, eq=False)
class Bound:
    """One model under one flow from one state, compiled and packed.

    Attributes
    ----------
    system : CompiledSystem
        The compiled system for the model class, the flow pattern, the clock and the
        components zero in ``state`` (pruned).
    constants : ndarray, shape (k,)
        The parameter vector ``c`` in ``system.parameters`` order (the model's parameters,
        then the flow's); a fresh array per :func:`bind`, which a driver may use as a work
        array (the creep driver overwrites its last entry, the rate).
    layout : StateLayout
        The system's map between named fields and the unknowns.
    y0 : ndarray, shape (m,)
        The unknowns of ``state`` (``m = system.size``).
    state : dict
        The validated physical state: scalars as 0-d arrays, tensors as ``(2, 2)`` arrays.
    flow : Flow
        The flow bound to.
    """

    system: CompiledSystem
    constants: np.ndarray
    layout: StateLayout
    y0: np.ndarray
    state: dict
    flow: Flow


def bind(model, flow: Flow, state: dict | None = None, clock: str | None = None, *,
         time: float = 0.0, prune: bool = True) -> Bound:
    """Bind ``model`` to ``flow`` from ``state``.

    Parameters
    ----------
    model : ConstitutiveModel
        The continuum model.
    flow : Flow
        The flow (constant or harmonic rate).
    state : dict, optional
        Fields by name updating the model's rest state (default: the rest state);
        validated (``ValueError`` for unknown names, wrong shapes, non-finite values or what
        the model's ``check_initial`` refuses).
    clock : {"strain", "time"}, optional
        The integration clock (default: ``"strain"`` for a constant rate ``> 0``, else
        ``"time"``).
    time : float
        The time of ``state`` (the initial value of a ``time`` unknown at harmonic rates).
    prune : bool
        Compile without the tensor components zero in ``state`` (default); ``False`` keeps
        every component (a linearisation about rest needs those the rest state zeroes).

    Returns
    -------
    Bound
    """
    st = initial_state(model, state)
    if prune:
        system = system_for(model, flow, st, clock)
    else:
        waveform = "constant" if flow.frequency is None else "harmonic"
        system = compiled_system(type(model), flow, clock or clock_for(flow), frozenset(),
                                 waveform)
    params = model.parameters
    layout = layout_for(type(model), system)
    return Bound(system, parameter_vector(system, params, flow), layout,
                 layout.pack(st, params, flow.rate, time), st, flow)
