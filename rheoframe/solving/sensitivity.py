"""Forward parameter sensitivities: the state and ``dy/dtheta`` integrated together.

For the component system ``dy/ds = f(y; c)`` of :mod:`rheoframe.constitutive.derive` and parameters
``theta`` (entries of ``c``, by name), the sensitivities ``S_j = dy/dtheta_j`` obey

    dS_j/ds = J(y) S_j + df/dtheta_j,        J = df/dy,

from ``S_j(0) = dy0/dtheta_j``.  :func:`derive_sensitivity` forms the augmented system
``[y; S_1; ...; S_k]`` (``m (1 + k)`` unknowns) with sympy: its right-hand side, its exact
Jacobian (the blocks ``d(J S_j)/dy`` included, so that the Rosenbrock method keeps its
order on the sensitivities) and ``df/dtheta``, shape ``(m, k)``, printed as the extra
function ``parameter_jacobian(y, c, out)`` (steady states: ``dy*/dtheta = -J^{-1}
df/dtheta``).  :func:`sensitivity_system` compiles it with
:mod:`rheoframe.constitutive.codegen` (the same generated module layout and the same
compiled Rosenbrock kernel, cached on disk), so any :class:`~rheoframe.solvers.Rosenbrock`
integrates it as it integrates the model.

Memo table: :data:`SENSITIVITY_SYSTEMS` (see :mod:`rheoframe.memo`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rheoframe import cache
from rheoframe.constitutive.codegen import CompiledSystem, _function, generate_source
from rheoframe.constitutive.unknowns import Variable
from rheoframe.memo import BoundedMemo

__all__ = ["derive_sensitivity", "sensitivity_source", "sensitivity_system",
           "parameter_jacobian", "sensitivity_label", "SENSITIVITY_SYSTEMS"]

#: Compiled sensitivity systems by ``(model class, flow name, flow shape, clock, pruned
#: set, waveform, parameters)``, with the bindings their cache key was computed through.
SENSITIVITY_SYSTEMS = BoundedMemo("compiled sensitivity systems by pattern", 32)


def sensitivity_label(label: str, parameter: str) -> str:
    """Label of the unknown ``d label / d parameter`` (e.g. ``"d(perimeter)/d(alpha)"``)."""
    return f"d({label})/d({parameter})"


def derive_sensitivity(system, wrt: tuple[str, ...]):
    """The augmented system of ``system`` (a :class:`~rheoframe.constitutive.derive.System`) and the
    sensitivities to the parameters ``wrt``.

    Parameters
    ----------
    system : System
        The derived component system, ``m`` unknowns.
    wrt : tuple of str
        Names in ``system.parameters`` (not the flow's rate), ``k >= 1`` of them, no repeats.

    Returns
    -------
    augmented : System
        Unknowns ``y`` then ``S_1 .. S_k`` (``m (1 + k)``), right-hand side
        ``[f; J S_1 + df/dtheta_1; ...]``, its exact Jacobian; stress and stress rate those
        of ``system`` (they read the first ``m`` unknowns only).
    parameter_jacobian : sympy.Matrix, shape (m, k)
        ``df/dtheta``.

    Raises
    ------
    ValueError
        If ``wrt`` is empty, repeats a name, or names something not a model parameter.
    """
    import sympy as sp

    wrt = tuple(wrt)
    model_parameters = tuple(system.parameters[:len(system.parameters)
                                               - _flow_entries(system)])
    if not wrt or len(set(wrt)) != len(wrt) or not set(wrt) <= set(model_parameters):
        raise ValueError(f"wrt must name distinct parameters of {system.model} "
                         f"{model_parameters}, at least one; got {wrt}")
    symbols = {str(s): s for s in system.c}
    y = list(system.y)
    m = len(y)
    f = sp.Matrix(system.rhs)
    J = system.jacobian
    dfdp = sp.Matrix.hstack(*(f.diff(symbols[p]) for p in wrt))
    columns, variables = [], list(system.variables)
    for p in wrt:
        S = sp.Matrix([sp.Symbol(f"d_{yi}__{p}", real=True) for yi in y])
        columns.append(S)
        variables += [Variable(sensitivity_label(v.label, p)) for v in system.variables]
    rhs = list(f)
    for j, S in enumerate(columns):
        rhs += [sp.expand(e) for e in J * S + dfdp[:, j]]
    y_aug = tuple(y) + tuple(s for S in columns for s in S)
    augmented = dataclasses.replace(
        system, variables=tuple(variables), y=y_aug, rhs=tuple(rhs),
        jacobian=sp.Matrix(rhs).jacobian(y_aug) if m else sp.zeros(0, 0))
    return augmented, dfdp


def _flow_entries(system) -> int:
    """Number of flow entries at the end of the parameter vector (rate; or amplitude and
    frequency of a harmonic rate).
    """
    return 2 if system.parameters[-1] == "frequency" else 1


def sensitivity_source(system, wrt: tuple[str, ...]) -> str:
    """Python/numba source of the augmented system (:func:`derive_sensitivity`): the module
    :func:`rheoframe.constitutive.codegen.generate_source` writes for it, plus
    ``parameter_jacobian`` (``df/dtheta`` of the unaugmented system, ``(m, k)``) and
    ``SENSITIVITY_PARAMETERS``.
    """
    augmented, dfdp = derive_sensitivity(system, wrt)
    entries = [(f"out[{i}, {j}]", dfdp[i, j]) for i in range(dfdp.rows)
               for j in range(dfdp.cols)]
    return (generate_source(augmented) + "\n\n"
            + _function("parameter_jacobian", "MATRIX_FUNCTION", "(y, c, out)", system,
                        entries)
            + f"\n\n\nSENSITIVITY_PARAMETERS = {tuple(wrt)!r}\n")


def sensitivity_system(model_cls: type, flow, clock: str = "strain",
                       zero: frozenset = frozenset(), waveform: str = "constant",
                       wrt: tuple[str, ...] = ()) -> CompiledSystem:
    """The compiled augmented system of ``model_cls`` under ``flow`` (the arguments of
    :func:`rheoframe.constitutive.codegen.compiled_system`) for the sensitivities to ``wrt``.

    Returns
    -------
    CompiledSystem
        Its unknowns are the model's ``m`` followed by ``d y / d wrt[j]`` for each ``j``;
        ``rosenbrock`` integrates them all; the module also holds
        ``parameter_jacobian(y, c, out)``, ``out`` of shape ``(m, len(wrt))``.
    """
    zero, wrt = frozenset(zero), tuple(wrt)
    pattern = (model_cls, flow.name, flow.shape, clock, zero, waveform, wrt)
    held = SENSITIVITY_SYSTEMS.peek(pattern)
    if held is not None and held[1].unchanged():
        return held[0]
    key, bindings = cache.keyed(model_cls, "sensitivity system", flow.name, flow.shape,
                                clock, zero, waveform, wrt, cache.module_digest(__name__))

    def source() -> str:
        from rheoframe.constitutive.derive import derive

        return sensitivity_source(derive(model_cls, flow.shape, clock, zero,
                                         flow_kind=flow.name, waveform=waveform), wrt)

    module = cache.cached_module(f"rf_sens_{model_cls.__name__.lower()}", key, source)
    system = CompiledSystem(key, model_cls.__name__, flow.name, clock,
                            tuple(module.VARIABLES), tuple(module.PRUNED),
                            tuple(module.PARAMETERS), module)
    SENSITIVITY_SYSTEMS.put(pattern, (system, bindings))
    return system


def parameter_jacobian(system: CompiledSystem, y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``df/dtheta`` at unknowns ``y`` ``(m,)`` (the model's, not augmented) and parameter
    vector ``c``: shape ``(m, k)``, from a :func:`sensitivity_system`.
    """
    k = len(system.module.SENSITIVITY_PARAMETERS)
    out = np.empty((y.size, k))
    system.module.parameter_jacobian(np.ascontiguousarray(y, dtype=float), c, out)
    return out
