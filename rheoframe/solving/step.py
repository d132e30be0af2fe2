"""The instantaneous strain step: the exact limit of an ever faster ramp.

A ramp of strain at constant rate ``r`` integrates, against strain ``s = r t``,

    dy/ds = f(y; r) / r,

with ``y`` the unknowns of the time-clock system (``field - reference`` for scalars with a
reference, tensor components as they are, no rate scaling).  A step is the limit
``r -> inf``: this module derives, once per model class and flow pattern,

    F(y) = lim_{eps -> 0+} f(y; 1/eps) eps

with sympy, and integrates ``dy/ds = F(y)`` over ``[0, strain]``.  What survives the limit is
the kinematics; what relaxes at a finite rate drops out.  For the tissue model, for instance,
``c = sigma + I`` maps affinely (``c -> F c F^T``), ``p`` grows by the strain and ``a`` tends
to ``(2 beta / tau0)(1 - exp(-strain))``.

Where ``F`` is affine in ``y`` (``F = A y + b``, decided symbolically; every model shipped
here), the step is the matrix exponential of the augmented system,
``[y; 1](strain) = expm(strain [[A, b], [0, 0]]) [y; 1]`` (:func:`scipy.linalg.expm`): exact
to round-off, no integration.  Otherwise the limit system, its relaxation terms gone, is not
stiff; it is integrated with DOP853 at ``rtol = 1e-12`` (through
:meth:`rheoframe.solvers.Scipy.integrate`).

Only continuum models (:class:`~rheoframe.constitutive.model.ConstitutiveModel`) have a
symbolic law to take the limit of; for any other material impose the step as a fast ramp.
The derived limit is printed to a module in the code cache (:mod:`rheoframe.cache`), so a
warm process does no sympy work.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rheoframe.cache import cached_module
from rheoframe.cache import key as cache_key
from rheoframe.constitutive.layout import StateLayout
from rheoframe.constitutive.unknowns import Variable
from rheoframe.flow import SIMPLE_SHEAR
from rheoframe.memo import BoundedMemo
from rheoframe.solvers import Scipy, SolverError
from rheoframe.solving.bind import initial_state

if TYPE_CHECKING:
    from rheoframe.constitutive.model import ConstitutiveModel

__all__ = ["StepSystem", "step_system", "instantaneous_step", "affine_step", "integrated_step",
           "STEP_SYSTEMS"]

RTOL = 1e-12      # relative tolerance of the limit integration
ATOL = 1e-16      # absolute floor, far below any resolved field value
#: Instantaneous-step systems by (model class, flow shape) (see :mod:`rheoframe.memo`).
STEP_SYSTEMS = BoundedMemo("instantaneous-step systems", 64)


@dataclass(frozen=True)
class StepSystem:
    """The ``rate -> inf`` limit of one model class's strain-clock equations.

    Attributes
    ----------
    model : str
        Model class name.
    variables : tuple of Variable
        The unknowns (unpruned; ``rate_power == 0``), in order.
    parameters : tuple of str
        Order of the parameter vector ``c`` (the model's parameters; no rate).
    rhs : tuple of str
        ``F(y) = lim d y / d(strain)``, as printed by sympy.
    function : callable
        ``function(y, c) -> ndarray`` of shape ``(len(variables),)``: ``F`` numerically.
    affine : callable or None
        ``affine(c) -> (A, b)``, shapes ``(m, m)`` and ``(m,)``, where ``F(y) = A y + b``
        identically in ``y``; ``None`` where ``F`` is not affine.
    """

    model: str
    variables: tuple[Variable, ...]
    parameters: tuple[str, ...]
    rhs: tuple[str, ...]
    function: Callable[[np.ndarray, np.ndarray], np.ndarray]
    affine: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None


def step_system(model_cls: type, shape: tuple = SIMPLE_SHEAR) -> StepSystem:
    """Derive (once per class and flow pattern; remembered in :data:`STEP_SYSTEMS`) the
    instantaneous-step system.

    Parameters
    ----------
    model_cls : type
        A :class:`~rheoframe.constitutive.model.ConstitutiveModel` subclass.
    shape : 2x2 nested tuple
        Velocity-gradient pattern ``L = rate * shape`` (default: simple shear).

    Raises
    ------
    ValueError
        If some ``d y / d(strain)`` has no finite limit as the rate grows (the model has no
        instantaneous step; impose a finite ramp instead).
    """
    return STEP_SYSTEMS.get((model_cls, shape), lambda: _step_system(model_cls, shape))


def _step_system(model_cls: type, shape: tuple) -> StepSystem:
    key = cache_key(model_cls, "instantaneous step", shape)
    module = cached_module(f"rf_step_{model_cls.__name__.lower()}", key,
                           lambda: _limit_source(model_cls, shape))
    variables = tuple(Variable(**v) for v in module.VARIABLES)

    def function(y: np.ndarray, cvec: np.ndarray) -> np.ndarray:
        return np.array(module.limit(y, cvec), dtype=float)

    def affine(cvec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A, b = module.affine(cvec)
        return np.array(A, dtype=float), np.array(b, dtype=float)

    return StepSystem(model_cls.__name__, variables, tuple(module.PARAMETERS),
                      tuple(module.RHS), function, affine if module.AFFINE else None)


def _limit_source(model_cls: type[ConstitutiveModel], shape: tuple) -> str:
    """Derive the limit with sympy and print it as a numpy module (written to the cache)."""
    import sympy as sp
    from sympy.printing.numpy import NumPyPrinter

    from rheoframe.constitutive.derive import SIGNED_RATE, derive

    system = derive(model_cls, shape, clock="time", transform=True, flow_kind="step")
    eps = sp.Symbol("eps", positive=True)                  # eps = 1 / rate
    rhs = []
    for variable, f in zip(system.variables, system.rhs, strict=True):
        per_strain = sp.simplify((f / SIGNED_RATE).subs(SIGNED_RATE, 1 / eps))
        limit = sp.limit(per_strain, eps, 0, "+")
        if (limit.has(sp.oo, -sp.oo, sp.zoo, sp.nan, sp.Limit, sp.AccumBounds)
                or eps in limit.free_symbols):
            raise ValueError(f"{model_cls.__name__}: d {variable.label} / d strain has no "
                             f"finite limit as the rate grows ({limit}); it has no "
                             f"instantaneous step, impose a finite ramp instead")
        rhs.append(limit)
    parameters = tuple(model_cls._parameter_specs)
    printer = NumPyPrinter({"fully_qualified_modules": True})
    lines = [f'"""Generated by rheoframe.solving.step: instantaneous-step limit of '
             f'{model_cls.__name__}. Do not edit."""', "import numpy", "",
             f"VARIABLES = {[vars(v) for v in system.variables]!r}",
             f"PARAMETERS = {parameters!r}", f"RHS = {[str(e) for e in rhs]!r}", "", "",
             "def limit(y, c):"]
    lines += [f"    {v} = y[{i}]" for i, v in enumerate(system.y)]
    lines += [f"    {k} = c[{i}]" for i, k in enumerate(parameters)]
    lines.append(f"    return [{', '.join(printer.doprint(e) for e in rhs)}]")
    y = list(system.y)
    jacobian = [[sp.simplify(sp.diff(e, v)) for v in y] for e in rhs]
    affine = all(not (entry.free_symbols & set(y)) for row in jacobian for entry in row)
    lines += ["", "", f"AFFINE = {affine}"]
    if affine:                          # F = A y + b: print A and b = F(0)
        offset = [sp.simplify(e.subs({v: 0 for v in y})) for e in rhs]
        lines += ["", "", "def affine(c):"]
        lines += [f"    {k} = c[{i}]" for i, k in enumerate(parameters)]
        rows = ", ".join("[" + ", ".join(printer.doprint(e) for e in row) + "]"
                         for row in jacobian)
        lines.append(f"    return [{rows}], [{', '.join(printer.doprint(e) for e in offset)}]")
    return "\n".join(lines) + "\n"


def _layout(model: ConstitutiveModel, system: StepSystem) -> StateLayout:
    ranks = {name: spec.rank for name, spec in type(model)._field_specs.items()}
    return StateLayout(system.variables, ranks)


def instantaneous_step(model: ConstitutiveModel, strain: float, *,
                       shape: tuple = SIMPLE_SHEAR,
                       initial: dict | None = None) -> dict[str, float | np.ndarray]:
    """The state right after an instantaneous step of ``strain``.

    Parameters
    ----------
    model : ConstitutiveModel
        The continuum model.
    strain : float
        Step amplitude ``> 0`` (dimensionless): shear strain, or ``rate * t`` for another
        pattern.
    shape : 2x2 nested tuple
        Velocity-gradient pattern of the step (default: simple shear,
        ``Flow.simple_shear(1).shape``).
    initial : dict, optional
        State before the step by field name (default: :meth:`rest_state`).

    Returns
    -------
    dict
        The state after the step: scalars as floats, tensors as ``(2, 2)`` arrays; ready to
        pass as ``initial`` to ``model.respond``.

    Raises
    ------
    TypeError
        If ``model`` is not a :class:`~rheoframe.constitutive.model.ConstitutiveModel`.
    ValueError
        If ``strain`` is not finite and ``> 0``, or the limit diverges for this model or at
        these parameters (e.g. a fluidity drive that grows without bound with the rate).
    """
    if not callable(getattr(type(model), "evolution", None)):   # a ConstitutiveModel's law
        raise TypeError(f"{type(model).__name__} has no symbolic law to take the "
                        f"instantaneous-step limit of; impose the step as a finite ramp")
    if not (np.isfinite(strain) and strain > 0):
        raise ValueError(f"strain = {strain!r} must be a finite number > 0")
    system = step_system(type(model), shape)
    parameters = model.parameters
    c = np.array([parameters[k] for k in system.parameters])
    layout = _layout(model, system)
    y0 = layout.pack(initial_state(model, initial), parameters)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = system.function(y0, c)
    if not np.all(np.isfinite(slope)):
        bad = [v.label for v, s in zip(system.variables, slope, strict=True)
               if not np.isfinite(s)]
        raise ValueError(f"{model!r}: d {', '.join(bad)} / d strain diverges as the rate "
                         f"grows at these parameters; no instantaneous step, impose a finite "
                         f"ramp instead")
    if system.affine is not None:
        end = affine_step(system, y0, c, float(strain))
    else:
        try:
            end = integrated_step(system, y0, c, float(strain))
        except SolverError as exc:
            raise ValueError(f"{model!r}: the instantaneous step of strain {strain:g} "
                             f"failed: {exc}") from None
    if not np.all(np.isfinite(end)):
        raise ValueError(f"{model!r}: the instantaneous step of strain {strain:g} is not "
                         f"finite")
    return layout.unpack(end, parameters)


def affine_step(system: StepSystem, y0: np.ndarray, c: np.ndarray, strain: float) -> np.ndarray:
    """``y(strain)`` of ``dy/ds = A y + b`` exactly: ``expm(strain [[A, b], [0, 0]]) [y0; 1]``.

    Parameters
    ----------
    system : StepSystem
        A limit system with ``system.affine`` (not ``None``).
    y0 : ndarray, shape (m,)
        Unknowns before the step.
    c : ndarray
        Parameter vector, in ``system.parameters`` order.
    strain : float
        Step amplitude (dimensionless).

    Returns
    -------
    ndarray, shape (m,)
    """
    from scipy.linalg import expm

    A, b = system.affine(c)  # type: ignore[misc]  # callers check it is not None
    m = y0.size
    augmented = np.zeros((m + 1, m + 1))
    augmented[:m, :m] = A
    augmented[:m, m] = b
    return (expm(strain * augmented) @ np.append(y0, 1.0))[:m]


def integrated_step(system: StepSystem, y0: np.ndarray, c: np.ndarray,
                    strain: float) -> np.ndarray:
    """``y(strain)`` of ``dy/ds = F(y)`` by DOP853 at ``rtol = RTOL`` (any limit system).

    Same parameters and return as :func:`affine_step`; raises
    :class:`~rheoframe.solvers.SolverError` if the integration fails.
    """
    return Scipy("DOP853", rtol=RTOL, atol=ATOL).integrate(
        lambda s, y: system.function(y, c), y0, np.array([0.0, strain])).y[-1]
