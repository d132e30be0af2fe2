"""Compile a derived :class:`~.derive.System` to numba functions, cached on disk.

The generated module is the only numeric copy of a model's equations.  It is written once
per cache key (:mod:`rheoframe.cache`: rheoframe's version, the library versions, the
source of the code generator, the model class with everything its code reaches, the flow
pattern, clock, pruned set and waveform) and compiled by numba with ``cache=True``; a warm
start imports it without touching sympy.

In a process, compiled systems are remembered by *pattern* (model class, flow pattern,
clock, pruned set, waveform; :data:`MEMO_SIZE` of them, in a
:class:`~rheoframe.memo.BoundedMemo`; :mod:`rheoframe.memo` lists every memo): the key is
computed once per pattern, not once per model object, and a later call only checks, by
identity, that every name the key's fingerprint read through still refers to the same object
(:class:`rheoframe.cache.Bindings`); if one was rebound (a helper or constant redefined in
a notebook or a reloaded module), the key is computed again.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from types import ModuleType

import numpy as np

from rheoframe import cache
from rheoframe.memo import BoundedMemo

__all__ = ["CompiledSystem", "compiled_system", "MEMO_SIZE"]

#: Compiled systems kept in memory per process, by pattern.
MEMO_SIZE = 64
#: ``(model class, flow name, flow shape, clock, pruned set, waveform)`` to the compiled
#: system and the bindings its key was computed through.
_MEMO = BoundedMemo("compiled systems by pattern", MEMO_SIZE)


@dataclass(frozen=True, eq=False)
class CompiledSystem:
    """Compiled component system of one model class under one flow type.

    Attributes
    ----------
    variables : tuple of dict
        Integrated unknowns (``field``, ``component``, ``reference``, ``rate_power``,
        ``nonnegative``), in order.
    pruned : tuple of dict
        Components held at zero.
    parameters : tuple of str
        Order of the parameter vector; the last entry is the rate.
    rhs, jacobian, stress, stress_rate, shear_stress, rosenbrock, radau, dop853, stress_history
        Numba functions (see :mod:`rheoframe.solvers.signatures`); ``rosenbrock``,
        ``radau``, ``dop853`` and ``stress_history`` are the integrators and output loop
        compiled with them (each on its first call).
    """

    key: str
    model: str
    flow_kind: str
    clock: str
    variables: tuple
    pruned: tuple
    parameters: tuple
    module: ModuleType

    @property
    def size(self) -> int:
        """Number of integrated unknowns."""
        return len(self.variables)

    def __getattr__(self, name):
        if name in ("rhs", "jacobian", "stress", "stress_rate", "shear_stress", "rosenbrock",
                    "radau", "dop853", "stress_history"):
            return getattr(self.module, name)
        raise AttributeError(name)

    @cached_property
    def _labels(self) -> list[str]:
        return [_label(v) for v in self.variables]

    def labels(self) -> list[str]:
        """Labels of the unknowns, e.g. ``["perimeter", "orientation_xy"]``."""
        return list(self._labels)

    @cached_property
    def lower_bounds(self) -> np.ndarray:
        """Lower bounds of the unknowns: 0 for declared non-negative ones, else -inf."""
        return np.array([0.0 if v["nonnegative"] else -np.inf for v in self.variables])


def _label(v: dict) -> str:
    return v["field"] if v["component"] is None else f"{v['field']}_{v['component']}"


def compiled_system(model_cls: type, flow, clock: str = "strain",
                    zero: frozenset = frozenset(),
                    waveform: str = "constant") -> CompiledSystem:
    """The compiled system for a model class, a :class:`~rheoframe.flow.Flow` pattern, a
    clock, the initially-zero components and the rate's waveform.

    The cache key (a fingerprint of the model class and all it reaches) is computed once per
    pattern and process; later calls cost a dictionary look-up and the identity checks of
    :meth:`rheoframe.cache.Bindings.unchanged`, so a helper or constant *rebound* in a
    running session is picked up, while one changed in place (an array's entries) is not
    (see :mod:`rheoframe.constitutive.codegen`).
    """
    zero = frozenset(zero)
    pattern = (model_cls, flow.name, flow.shape, clock, zero, waveform)
    held = _MEMO.peek(pattern)
    if held is not None and held[1].unchanged():
        return held[0]
    key, bindings = cache.keyed(model_cls, "compiled system", flow.name, flow.shape, clock,
                                zero, waveform)
    if held is not None and held[0].key == key:        # rebound to an equal value
        system = held[0]
    else:
        def source() -> str:
            from rheoframe.constitutive.derive import derive

            return generate_source(derive(model_cls, flow.shape, clock, zero,
                                          flow_kind=flow.name, waveform=waveform))

        module = cache.cached_module(f"rf_{model_cls.__name__.lower()}", key, source)
        system = CompiledSystem(key, model_cls.__name__, flow.name, clock,
                                tuple(module.VARIABLES), tuple(module.PRUNED),
                                tuple(module.PARAMETERS), module)
    _MEMO.put(pattern, (system, bindings))
    return system


def _function(name: str, signature: str, args: str, system, outputs) -> str:
    """Source of one numba function: unpack, common subexpressions, assignments."""
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    printer = PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})
    exprs = [e for _, e in outputs]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = [f"@njit({signature}, cache=True, inline=\"always\")", f"def {name}{args}:"]
    lines += [f"    {s} = y[{i}]" for i, s in enumerate(system.y)]
    lines += [f"    {s} = c[{i}]" for i, s in enumerate(system.c)]
    lines += [f"    {s} = {printer.doprint(e)}" for s, e in replacements]
    for (target, _), e in zip(outputs, reduced, strict=True):
        lines.append(f"    {target} = {printer.doprint(e)}" if target != "return"
                     else f"    return {printer.doprint(e)}")
    if len(lines) == 2 + len(system.y) + len(system.c):
        lines.append("    pass")
    return "\n".join(lines)


def generate_source(system) -> str:
    """Python/numba source of a :class:`~rheoframe.constitutive.derive.System`."""
    m = len(system.y)
    rhs = [(f"out[{i}]", e) for i, e in enumerate(system.rhs)]
    jac = [(f"out[{i}, {j}]", system.jacobian[i, j]) for i in range(m) for j in range(m)]
    stress = [(f"out[{i}, {j}]", system.stress[i, j]) for i in range(2) for j in range(2)]
    srate = [(f"out[{i}, {j}]", system.stress_rate[i, j]) for i in range(2) for j in range(2)]
    var = [dict(field=v.field, component=v.component, reference=v.reference,
                rate_power=v.rate_power, nonnegative=v.nonnegative) for v in system.variables]
    pruned = [dict(field=v.field, component=v.component, reference=v.reference,
                   rate_power=v.rate_power, nonnegative=v.nonnegative) for v in system.pruned]
    from rheoframe.solvers import dop853, radau, rosenbrock

    header = [
        f'"""Generated by rheoframe.constitutive.codegen: {system.model} in {system.flow_kind}, '
        f'{system.clock} clock. Do not edit."""',
        "import math  # noqa: F401",
        "import numpy as np",
        "from numba import njit",
        "from rheoframe.solvers.rosenbrock import Controller, Tableau, Tolerances, integrate",
        "from rheoframe.solvers.radau import Newton, integrate as integrate_radau",
        "from rheoframe.solvers.dop853 import integrate as integrate_dop853",
        "from rheoframe.solvers.signatures import MATRIX_FUNCTION, SCALAR_FUNCTION, "
        "VECTOR_FUNCTION",
        f"VARIABLES = {var!r}",
        f"PRUNED = {pruned!r}",
        f"PARAMETERS = {tuple(str(s) for s in system.parameters)!r}",
        "#: Number of unknowns: a compile-time constant of the kernels (unrolled loops).",
        f"SIZE = {m}",
    ]
    parts = [
        "\n".join(header),
        _function("rhs", "VECTOR_FUNCTION", "(y, c, out)", system, rhs),
        _function("jacobian", "MATRIX_FUNCTION", "(y, c, out)", system, jac),
        _function("stress", "MATRIX_FUNCTION", "(y, c, out)", system, stress),
        _function("stress_rate", "MATRIX_FUNCTION", "(y, c, out)", system, srate),
        _function("shear_stress", "SCALAR_FUNCTION", "(y, c)", system,
                  [("return", system.stress[0, 1])]),
        "@njit(cache=True)\n" + rosenbrock.kernel_source(),
        "@njit(cache=True)\n" + radau.kernel_source(),
        "@njit(cache=True)\n" + dop853.kernel_source(),
        "@njit(cache=True)\ndef stress_history(Y, c, out):\n"
        "    for i in range(Y.shape[0]):\n        stress(Y[i], c, out[i])",
    ]
    return "\n\n\n".join(parts) + "\n"


def parameter_vector(system: CompiledSystem, parameters: dict, flow) -> np.ndarray:
    """The parameter vector ``c`` in the order the generated code expects: the model's
    parameters, then the flow's (``rate``, or ``rate_amplitude`` and ``frequency``).
    """
    flow_values = {"rate": flow.rate, "rate_amplitude": flow.rate, "frequency": flow.frequency}
    return np.array([parameters[k] if k in parameters else flow_values[k]
                     for k in system.parameters], dtype=float)
