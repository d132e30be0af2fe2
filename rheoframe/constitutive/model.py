"""The abstract tensorial constitutive model.

A model is its state fields, its parameters, its evolution law written once in
frame-invariant form, and its stress.  Everything else (component equations for a flow,
pruning, Jacobian, compiled code, solvers) comes from the framework::

    class Maxwell(ConstitutiveModel):
        conformation = SymmetricTensor("elastic strain sigma, dimensionless")
        modulus = Parameter(1.0, "shear modulus G, stress", lower=0)
        relaxation_time = Parameter(1.0, "lambda, time", lower=0)

        @staticmethod
        def evolution(state, par, kin):
            return {"conformation": 2 * kin.D - state.conformation / par.relaxation_time}

        @staticmethod
        def stress(state, par):
            return par.modulus * state.conformation
"""

from __future__ import annotations

from abc import abstractmethod
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.constitutive.fields import Parameter, Scalar, SymmetricTensor
from rheoframe.constitutive.unknowns import COMPONENTS
from rheoframe.flow import SIMPLE_SHEAR, Flow, Loading
from rheoframe.material import Capabilities, Material, PeriodicState, SteadyState

__all__ = ["ConstitutiveModel"]


class ConstitutiveModel(Material):
    """Base class of continuum models; subclasses declare fields and parameters.

    Parameters are passed as keyword arguments, validated at construction (``ValueError``
    naming the parameter and its allowed range) and read back as attributes.  Instances
    are immutable.
    """

    capabilities = Capabilities(restart=True, instantaneous_step=True, stress_control=True)
    _parameter_specs: ClassVar[dict[str, Parameter]]        # set for each subclass
    _field_specs: ClassVar[dict[str, Scalar | SymmetricTensor]]
    #: ``(field, label, (i, j))`` of every tensor component, e.g. ``("sigma", "sigma_xy",
    #: (0, 1))``: what the pruning of a compiled system looks at
    _tensor_components: ClassVar[tuple[tuple[str, str, tuple[int, int]], ...]]
    _values: dict[str, float]                                 # the parameters, set once

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        members: dict[str, Any] = {}
        for klass in reversed(cls.__mro__):
            members.update(vars(klass))
        cls._parameter_specs = {k: v for k, v in members.items() if isinstance(v, Parameter)}
        cls._field_specs = {
            k: v for k, v in members.items() if isinstance(v, Scalar | SymmetricTensor)
        }
        cls._tensor_components = tuple(
            (name, f"{name}_{comp}", ij) for name, spec in cls._field_specs.items()
            if spec.rank == 2 for comp, ij in COMPONENTS.items())
        if "time" in cls._field_specs or {"rate", "rate_amplitude", "frequency"} & set(
                cls._parameter_specs):
            raise TypeError(f"{cls.__name__}: 'time' (field) and 'rate', 'rate_amplitude', "
                            f"'frequency' (parameters) are reserved for the flow")

    def __init__(self, **parameters: float) -> None:
        unknown = set(parameters) - set(self._parameter_specs)
        if unknown:
            raise TypeError(f"{type(self).__name__} has no parameter(s) {sorted(unknown)}; "
                            f"parameters are {list(self._parameter_specs)}")
        values = {}
        for name, spec in self._parameter_specs.items():
            if name in parameters:
                values[name] = spec.validate(parameters[name])
            elif spec.default is None:
                raise TypeError(f"{type(self).__name__} needs parameter {name!r} "
                                f"({spec.description})")
            else:
                values[name] = float(spec.default)
        object.__setattr__(self, "_values", values)
        self.validate()

    def __setattr__(self, name, value) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable; use .replace(...)")

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v:g}" for k, v in self._values.items())
        return f"{type(self).__name__}({args})"

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self._values == other._values

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(self._values.items())))

    @property
    def parameters(self) -> dict[str, float]:
        """Parameter values by name (a copy)."""
        return dict(self._values)

    def replace(self, **changes: float):
        """A copy with some parameters changed."""
        return type(self)(**{**self._values, **changes})

    def validate(self) -> None:
        """Cross-parameter checks; override to add some (raise ``ValueError``)."""

    # --- what a model writes -------------------------------------------------------------

    @staticmethod
    @abstractmethod
    def evolution(state: SimpleNamespace, par: SimpleNamespace, kin: SimpleNamespace) -> dict:
        """The evolution law in frame-invariant form (symbolic, derived once per class).

        Parameters
        ----------
        state : namespace of sympy expressions
            Scalars as symbols, tensors as symmetric 2x2 matrices, by field name.
        par : namespace of sympy symbols
            The parameters by name.
        kin : namespace
            ``kin.L`` (velocity gradient), ``kin.D`` (rate of strain) as 2x2 matrices and
            ``kin.rate`` (the invariant rate ``sqrt(2 D:D)``, non-negative).

        Returns
        -------
        dict
            For each field: ``d field / dt`` for scalars (homogeneous flow, so the material
            derivative), the upper-convected rate for tensors.
        """

    @staticmethod
    @abstractmethod
    def stress(state: SimpleNamespace, par: SimpleNamespace):
        """The stress tensor (symbolic 2x2 matrix) in terms of state and parameters."""

    @abstractmethod
    def rest_state(self) -> dict[str, float | np.ndarray]:
        """The state from which flows are switched on (numeric values by field name)."""

    # --- the material interface ------------------------------------------------------------

    @classmethod
    def parameter_specs(cls) -> dict[str, Parameter]:
        """Each parameter's declaration (default, description, ``lower``/``upper`` bounds)
        by name.
        """
        return dict(cls._parameter_specs)

    def respond(  # type: ignore[override]  # the options a continuum model takes, by name
            self, flow: Loading, times: np.ndarray, *, solver=None, initial=None,
            events=None, stop_at_event: bool = False) -> Response:
        """Integrate the response to the loading ``flow`` switched on at ``t = 0``.

        The driver is the loading type's entry in :data:`rheoframe.solving.drive.DRIVERS`.

        Parameters
        ----------
        flow : Flow, FlowHistory or ShearStress
            Imposed flow: constant or harmonic rate, or piecewise-constant segments; or an
            imposed shear stress (creep from rest, :func:`rheoframe.solving.creep.creep`).
        times : ndarray, shape (n,)
            Increasing output times, ``times[0] >= 0`` (a creep: ``times[0] = 0``).
        solver : Solver, optional
            Integrator and tolerances; default ``rheoframe.solvers.DEFAULT``
            (:class:`~rheoframe.solvers.Auto`: RODAS5 at its default tolerance).  A creep is
            integrated by scipy: a :class:`~rheoframe.solvers.Scipy` solver sets its method
            and ``rtol``, any other solver its ``rtol``
            (:func:`rheoframe.solving.creep.respond_to_stress`).
        initial : dict, optional
            Initial state by field name (default: :meth:`rest_state`); validated by
            :meth:`check_initial`.  Not for a creep (it starts from rest).
        events : dict, Crossing or sequence of Crossing, optional
            Crossings to locate (:class:`~rheoframe.solving.events.Crossing`: any field, tensor
            component, stress column, the strain or the time, or a function of the state,
            through a level, up, down or either way); ``{"shear_stress": level}`` is the
            upward crossing of the shear stress.  Reported in ``Response.info["events"]``
            by name (``time``, ``strain``, nan if never).  Under a constant or harmonic
            :class:`~rheoframe.flow.Flow` only.
        stop_at_event : bool
            With the dict form: stop integrating at the events (later outputs are nan),
            which skips work a run that only wants the event does not need.
        """
        from rheoframe.solvers import check_solver
        from rheoframe.solving.drive import driver_for

        driver = driver_for(flow)
        check_solver(solver)
        return driver(self, flow, times, solver=solver, initial=initial, events=events,
                      stop_at_event=stop_at_event)

    def steady_states(  # type: ignore[override]
            self, kind: str, rates, *, method: str = "auto", solver=None) -> SteadyState:
        """Steady states under a steady flow of type ``kind`` at each of ``rates``.

        Parameters
        ----------
        kind : str
            Flow type (``"simple_shear"``, ``"planar_extension"``).
        rates : array_like, shape (n,)
            Rates ``> 0``.
        method : {"auto", "closed form", "integrate"}
            ``"auto"`` uses the model's ``closed_form_steady`` where it has one for this
            flow, else verified integration (:mod:`rheoframe.solving.steady`).
        solver : Solver, optional
            Integrator for ``"integrate"``.

        Returns
        -------
        SteadyState
            One state per rate (a leading axis ``n``: ``stress`` ``(n, 2, 2)``, fields
            ``(n, ...)``); ``method`` ``"closed form"`` or ``"integration"``, and for
            integration ``info["strain"]``, the strain each rate needed.
        """
        from rheoframe.solving.steady import integrate_steady_state, steady_fields

        if method not in ("auto", "closed form", "integrate"):
            raise ValueError(f"method must be 'auto', 'closed form' or 'integrate', "
                             f"got {method!r}")
        rates = np.atleast_1d(np.asarray(rates, dtype=float))
        if method != "integrate":
            result = self.closed_form_steady(kind, rates)
            if result is not None:
                return SteadyState(stress=result[0], fields=result[1], method="closed form")
            if method == "closed form":
                raise ValueError(f"{type(self).__name__} has no closed-form steady {kind}")
        stresses, field_rows, strains = [], [], []
        for rate in rates:
            steady = integrate_steady_state(self, Flow.of_kind(kind, rate), solver=solver)
            stress, fields = steady_fields(self, steady.system, steady.y[None, :],
                                           steady.constants, rate)
            stresses.append(stress[0])
            field_rows.append(fields)
            strains.append(steady.strain)
        fields = {k: np.concatenate([f[k] for f in field_rows]) for k in field_rows[0]}
        return SteadyState(stress=np.stack(stresses), fields=fields, method="integration",
                           info={"strain": strains})

    def steady_state(self, flow: Flow, **options) -> SteadyState:
        """The steady state under ``flow`` (see :meth:`steady_states`)."""
        steady = self.steady_states(flow.kind, [flow.rate], **options)
        return SteadyState(stress=steady.stress[0],
                           fields={k: v[0] for k, v in steady.fields.items()},
                           method=steady.method)

    def periodic_state(self, flow: Flow, *, solver=None, **settings) -> PeriodicState:
        """The periodic response to the harmonic ``flow``, period by period
        (:meth:`Material.periodic_state`, :func:`rheoframe.solving.periodic.periodic_state`);
        ``solver`` defaults to a tight Rosenbrock (``rtol = 1e-10``,
        :data:`rheoframe.solving.periodic.SOLVER`).
        """
        from rheoframe.solving.periodic import SOLVER

        return super().periodic_state(flow, solver=SOLVER if solver is None else solver,
                                      **settings)

    def instantaneous_step(self, strain: float, *, shape: tuple = SIMPLE_SHEAR,
                           initial: dict | None = None) -> dict:
        """The exact state right after an instantaneous step (:mod:`rheoframe.solving.step`)."""
        from rheoframe.solving.step import instantaneous_step

        return instantaneous_step(self, strain, shape=shape, initial=initial)

    def tangent_modulus(self, flow: Flow, state: dict | None = None) -> np.ndarray:
        """``d stress / d strain`` (2x2) under ``flow`` at ``state`` (default: rest).

        For simple shear from rest, ``[0, 1]`` is the linear modulus ``G0``.
        """
        from rheoframe.solving.bind import bind

        bound = bind(self, flow, state)
        out = np.empty((2, 2))
        bound.system.stress_rate(bound.y0, bound.constants, out)
        return out

    def check_initial(self, state: dict) -> None:
        """Validate an initial state; override to add physical checks (``ValueError``)."""
