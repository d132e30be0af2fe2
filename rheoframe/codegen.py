"""Compile a derived :class:`~rheoframe.derive.System` to numba functions, cached on disk.

The generated module is the only numeric copy of a model's equations.  It is written once
per (model source, flow type, clock, pruned set, framework version) to the cache directory
(``$RHEOFRAME_CACHE_DIR``, else ``$XDG_CACHE_HOME/rheoframe``, else ``~/.cache/rheoframe``)
and compiled by numba with ``cache=True``; a warm start imports it without touching sympy.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import ModuleType

import numpy as np

__all__ = ["CompiledSystem", "compiled_system", "cache_dir"]

_FRAMEWORK_FILES = ("derive.py", "unknowns.py", "codegen.py", "tensor.py", "fields.py",
                    "solvers/signatures.py", "solvers/rosenbrock.py")
_MEMO: dict[tuple, CompiledSystem] = {}


def cache_dir() -> Path:
    """Directory of generated modules (created on demand)."""
    root = os.environ.get("RHEOFRAME_CACHE_DIR")
    if root is None:
        base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        root = Path(base) / "rheoframe"
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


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
    rhs, jacobian, stress, stress_rate, shear_stress, rosenbrock, stress_history
        Numba functions (see :mod:`rheoframe.solvers.signatures`); ``rosenbrock`` and
        ``stress_history`` are the integrator and output loop compiled with them.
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
        return len(self.variables)

    def __getattr__(self, name):
        if name in ("rhs", "jacobian", "stress", "stress_rate", "shear_stress", "rosenbrock",
                    "stress_history"):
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


def _code_digest(code, h) -> None:
    """Feed a code object (and the code objects nested in it) to ``h``."""
    h.update(code.co_code)
    h.update(repr(code.co_names).encode())
    for const in code.co_consts:
        if hasattr(const, "co_code"):
            _code_digest(const, h)
        else:
            h.update(repr(const).encode())


def _model_fingerprint(model_cls, h) -> None:
    """What the derived equations depend on: the source files of the model's classes and
    of the module-level helpers they use, or, for classes defined interactively (no file),
    the bytecode of their laws and the declarations."""
    files = set()
    for klass in model_cls.__mro__:
        if klass.__name__ in ("ConstitutiveModel", "Material", "ABC", "object"):
            continue
        module = sys.modules.get(klass.__module__)
        path = getattr(module, "__file__", None)
        if path is None:
            for name in ("evolution", "stress"):
                _code_digest(getattr(klass, name).__code__, h)
            h.update(repr(sorted(vars(klass).get("_field_specs", {}).items())).encode())
            h.update(repr(sorted(vars(klass).get("_parameter_specs", {}).items())).encode())
            continue
        files.add(path)
        package = klass.__module__.split(".")[0]
        for value in vars(module).values():      # helpers imported from the same package
            origin = getattr(value, "__module__", None) or ""
            helper = sys.modules.get(origin)
            if callable(value) and origin.split(".")[0] == package and hasattr(helper,
                                                                               "__file__"):
                files.add(helper.__file__)
    for path in sorted(files):
        h.update(Path(path).read_bytes())


def _key(model_cls, shape, clock: str, zero: frozenset) -> str:
    h = hashlib.sha256()
    here = Path(__file__).parent
    for name in _FRAMEWORK_FILES:
        h.update((here / name).read_bytes())
    h.update(f"{model_cls.__module__}.{model_cls.__qualname__}".encode())
    _model_fingerprint(model_cls, h)
    h.update(repr((shape, clock, sorted(zero))).encode())
    return h.hexdigest()[:20]


def compiled_system(model_cls, flow, clock: str = "strain", zero: frozenset = frozenset(),
                    waveform: str = "constant") -> CompiledSystem:
    """The compiled system for a model class, a :class:`~rheoframe.flow.Flow` pattern, a
    clock, the initially-zero components and the rate's waveform."""
    memo_key = (model_cls, flow.shape, clock, frozenset(zero), waveform)
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    key = _key(model_cls, (flow.shape, waveform), clock, frozenset(zero))
    path = cache_dir() / f"rf_{model_cls.__name__.lower()}_{key}.py"
    if not path.exists():
        from .derive import derive

        write_atomic(path, generate_source(derive(model_cls, flow.shape, clock, frozenset(zero),
                                                  flow_kind=flow.name, waveform=waveform)))
    module = load_module(path)
    system = CompiledSystem(key, model_cls.__name__, flow.name, clock,
                            tuple(module.VARIABLES), tuple(module.PRUNED),
                            tuple(module.PARAMETERS), module)
    _MEMO[memo_key] = system
    return system


def write_atomic(path: Path, source: str) -> None:
    """Write ``source`` to ``path`` atomically (concurrent processes see all or nothing)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(source)
    os.replace(tmp, path)


def load_module(path: Path) -> ModuleType:
    """Import a generated module from the cache."""
    name = f"rheoframe_generated_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _function(name: str, signature: str, args: tuple, system, outputs) -> str:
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
    """Python/numba source of a :class:`~rheoframe.derive.System`."""
    m = len(system.y)
    rhs = [(f"out[{i}]", e) for i, e in enumerate(system.rhs)]
    jac = [(f"out[{i}, {j}]", system.jacobian[i, j]) for i in range(m) for j in range(m)]
    stress = [(f"out[{i}, {j}]", system.stress[i, j]) for i in range(2) for j in range(2)]
    srate = [(f"out[{i}, {j}]", system.stress_rate[i, j]) for i in range(2) for j in range(2)]
    var = [dict(field=v.field, component=v.component, reference=v.reference,
                rate_power=v.rate_power, nonnegative=v.nonnegative) for v in system.variables]
    pruned = [dict(field=v.field, component=v.component, reference=v.reference,
                   rate_power=v.rate_power, nonnegative=v.nonnegative) for v in system.pruned]
    from .solvers.rosenbrock import kernel_source

    header = [
        f'"""Generated by rheoframe.codegen: {system.model} in {system.flow_kind}, '
        f'{system.clock} clock. Do not edit."""',
        "import math  # noqa: F401",
        "import numpy as np",
        "from numba import njit",
        "from rheoframe.solvers.rosenbrock import _dense, _lu, _solve",
        "from rheoframe.solvers.signatures import MATRIX_FUNCTION, SCALAR_FUNCTION, "
        "VECTOR_FUNCTION",
        f"VARIABLES = {var!r}",
        f"PRUNED = {pruned!r}",
        f"PARAMETERS = {tuple(str(s) for s in system.parameters)!r}",
    ]
    parts = [
        "\n".join(header),
        _function("rhs", "VECTOR_FUNCTION", "(y, c, out)", system, rhs),
        _function("jacobian", "MATRIX_FUNCTION", "(y, c, out)", system, jac),
        _function("stress", "MATRIX_FUNCTION", "(y, c, out)", system, stress),
        _function("stress_rate", "MATRIX_FUNCTION", "(y, c, out)", system, srate),
        _function("shear_stress", "SCALAR_FUNCTION", "(y, c)", system,
                  [("return", system.stress[0, 1])]),
        "@njit(cache=True)\n" + kernel_source(),
        "@njit(cache=True)\ndef stress_history(Y, c, out):\n"
        "    for i in range(Y.shape[0]):\n        stress(Y[i], c, out[i])",
    ]
    return "\n\n\n".join(parts) + "\n"


def parameter_vector(system: CompiledSystem, parameters: dict, flow) -> np.ndarray:
    """The parameter vector ``c`` in the order the generated code expects: the model's
    parameters, then the flow's (``rate``, or ``rate_amplitude`` and ``frequency``)."""
    flow_values = {"rate": flow.rate, "rate_amplitude": flow.rate, "frequency": flow.frequency}
    return np.array([parameters[k] if k in parameters else flow_values[k]
                     for k in system.parameters], dtype=float)
