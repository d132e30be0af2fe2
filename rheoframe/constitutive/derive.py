"""Symbolic derivation: from a model's tensorial law to the component ODEs it integrates.

For a model class and a flow type the framework

1. builds the kinematics (``L = rate * shape``, ``D``, invariant rate) with a positive rate,
2. expands the law into components (tensors: ``xx``, ``xy``, ``yy``) and adds the
   upper-convected terms,
3. changes variables to the integrated ones (``field - reference``, ``field / rate``),
4. changes the clock from time to strain ``s = rate t`` when asked,
5. prunes components that stay identically zero from the initial state, and
6. forms the analytic Jacobian, the stress and its strain derivative.

The result, a :class:`System`, is pure sympy; :mod:`rheoframe.constitutive.codegen` compiles it.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import sympy as sp

from rheoframe.constitutive.fields import Scalar, SymmetricTensor
from rheoframe.constitutive.tensor import convective_terms
from rheoframe.constitutive.unknowns import COMPONENTS, Variable

__all__ = ["Variable", "System", "derive", "COMPONENTS"]

RATE = sp.Symbol("rate", positive=True)          # strain clock: a positive constant rate
SIGNED_RATE = sp.Symbol("rate", real=True)       # time clock, constant rate of either sign
TIME = sp.Symbol("time", real=True)              # time clock, harmonic rate: time is a state
WAVEFORMS = ("constant", "harmonic")


@dataclass(frozen=True)
class System:
    """Component equations of one model under one flow type (symbolic).

    Attributes
    ----------
    variables : tuple of Variable
        The integrated unknowns, in order.
    pruned : tuple of Variable
        Components that stay identically zero (not integrated).
    parameters : tuple of str
        Order of the parameter vector ``c``; its last entry is the rate.
    y, c : tuple of sympy.Symbol
        Symbols of the unknowns and of the parameter vector.
    rhs : tuple of sympy.Expr
        ``dy/d(clock)``.
    jacobian : sympy.Matrix
        ``d rhs / d y``.
    stress : sympy.Matrix
        The 2x2 stress in terms of ``y`` and ``c``.
    stress_rate : sympy.Matrix
        ``d stress / d(clock)`` along the flow.
    """

    model: str
    flow_kind: str
    clock: str
    variables: tuple
    pruned: tuple
    parameters: tuple
    y: tuple
    c: tuple
    rhs: tuple
    jacobian: sp.Matrix
    stress: sp.Matrix
    stress_rate: sp.Matrix


def kinematics(shape, rate: sp.Expr = RATE) -> SimpleNamespace:
    """Symbolic ``L``, ``D`` and invariant rate ``sqrt(2 D:D)`` of ``L = rate * shape``."""
    L = rate * sp.Matrix(shape)
    D = (L + L.T) / 2
    invariant = sp.sqrt(2 * sum(D[i, j] ** 2 for i in range(2) for j in range(2)))
    return SimpleNamespace(L=L, D=D, rate=sp.simplify(invariant))


def _variables(model_cls, transform: bool, scale_by_rate: bool) -> list[Variable]:
    out = []
    for name, spec in model_cls._field_specs.items():
        if isinstance(spec, Scalar):
            out.append(Variable(name, None, spec.reference if transform else None,
                                int(spec.rate_scaled and transform and scale_by_rate),
                                spec.nonnegative))
        else:
            out.extend(Variable(name, comp) for comp in COMPONENTS)
    return out


def derive(model_cls, shape, clock: str = "strain", zero: frozenset = frozenset(),
           transform: bool = True, flow_kind: str = "custom",
           waveform: str = "constant") -> System:
    """Derive the component system of ``model_cls`` under ``flow_kind``.

    Parameters
    ----------
    model_cls : type
        A :class:`~rheoframe.constitutive.model.ConstitutiveModel` subclass.
    shape : 2x2 nested tuple
        Velocity-gradient pattern, ``L = rate * shape`` (e.g. ``Flow.simple_shear(1).shape``).
    clock : {"strain", "time"}
        Independent variable: strain ``s = rate t`` (constant ``rate > 0``) or time.
    zero : frozenset of str
        Labels (e.g. ``"orientation_yy"``) of components that are zero initially; those
        that stay identically zero are pruned.
    transform : bool
        Integrate ``field - reference`` and ``field / rate`` (see :class:`Scalar`).  With
        ``False`` the raw fields are the unknowns (used to compare with the paper).
    flow_kind : str
        Name of the flow, for labels.
    waveform : {"constant", "harmonic"}
        Time clock only: a constant rate of either sign (parameter ``rate``), or
        ``rate(t) = rate_amplitude cos(frequency t)`` with time appended to the unknowns.
    """
    if clock not in ("strain", "time"):
        raise ValueError(f"clock must be 'strain' or 'time', got {clock!r}")
    if waveform not in WAVEFORMS or (clock == "strain" and waveform != "constant"):
        raise ValueError(f"waveform must be one of {WAVEFORMS} (constant in strain clock), "
                         f"got {waveform!r}")
    par_names = tuple(model_cls._parameter_specs)
    par = SimpleNamespace(**{k: sp.Symbol(k, real=True) for k in par_names})
    extra: tuple[sp.Expr, ...]
    if clock == "strain":
        rate, extra = RATE, (RATE,)
    elif waveform == "constant":
        rate, extra = SIGNED_RATE, (SIGNED_RATE,)
    else:
        amplitude, frequency = sp.symbols("rate_amplitude frequency", real=True)
        rate, extra = amplitude * sp.cos(frequency * TIME), (amplitude, frequency)
    kin = kinematics(shape, rate)
    variables = _variables(model_cls, transform, scale_by_rate=clock == "strain")
    ysym = {v.label: sp.Symbol(v.label, real=True) for v in variables}

    # field values in terms of the unknowns
    state = {}
    for name, spec in model_cls._field_specs.items():
        if isinstance(spec, SymmetricTensor):
            xx, xy, yy = (ysym[f"{name}_{c}"] for c in COMPONENTS)
            state[name] = sp.Matrix([[xx, xy], [xy, yy]])
        else:
            v = next(v for v in variables if v.field == name)
            ref = getattr(par, v.reference) if v.reference else 0
            state[name] = ref + RATE ** v.rate_power * ysym[name]
    ns = SimpleNamespace(**state)

    law = model_cls.evolution(ns, par, kin)
    missing = set(model_cls._field_specs) - set(law)
    if missing:
        raise ValueError(f"{model_cls.__name__}.evolution gives no law for {sorted(missing)}")
    clock_factor = 1 / RATE if clock == "strain" else 1
    if waveform == "harmonic":
        variables.append(Variable("time"))
        ysym["time"] = TIME
        law = {**law, "time": 1}
    rhs = {}
    for v in variables:
        spec = model_cls._field_specs.get(v.field)
        if isinstance(spec, SymmetricTensor):
            rate_of_change = sp.Matrix(law[v.field]) + convective_terms(state[v.field], kin.L)
            i, j = COMPONENTS[v.component]  # type: ignore[index]  # tensors have components
            value = rate_of_change[i, j]
        else:
            value = law[v.field] / RATE ** v.rate_power
        rhs[v.label] = sp.expand(value * clock_factor)

    # prune components that stay identically zero
    candidates = {label for label in zero if label in rhs}
    while True:
        subs = {ysym[label]: 0 for label in candidates}
        keep = {label for label in candidates if sp.simplify(rhs[label].subs(subs)) == 0}
        if keep == candidates:
            break
        candidates = keep
    subs = {ysym[label]: 0 for label in candidates}
    kept = [v for v in variables if v.label not in candidates]
    pruned = tuple(v for v in variables if v.label in candidates)
    y = tuple(ysym[v.label] for v in kept)
    f = tuple(sp.simplify(rhs[v.label].subs(subs)) for v in kept)
    stress = sp.Matrix(model_cls.stress(ns, par)).subs(subs)
    stress = stress.applyfunc(sp.simplify)
    stress_rate = sp.zeros(2, 2)
    for yi, fi in zip(y, f, strict=True):
        stress_rate += stress.diff(yi) * fi
    return System(
        model=model_cls.__name__,
        flow_kind=flow_kind,
        clock=clock,
        variables=tuple(kept),
        pruned=pruned,
        parameters=par_names + tuple(str(e) for e in extra),
        y=y,
        c=tuple(getattr(par, k) for k in par_names) + extra,
        rhs=f,
        jacobian=sp.Matrix(f).jacobian(y) if y else sp.zeros(0, 0),
        stress=stress,
        stress_rate=stress_rate.applyfunc(sp.simplify),
    )
