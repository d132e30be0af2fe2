"""The one interface every protocol meets: a material answers a deformation history.

A *material* is anything with ``respond(loading, times) -> Response``: the continuum
:class:`~rheoframe.constitutive.model.ConstitutiveModel` subclasses answer by integrating their
evolution law, the vertex model by simulation.  What else a material can do it *declares*, in
:attr:`Material.capabilities`, and offers through methods with defaults here:

- flags in :class:`Capabilities`: ``restart`` (``respond(flow, times, initial=state)``, so
  protocols chain phases), ``instantaneous_step`` (:meth:`Material.instantaneous_step`, the
  exact step limit), ``stress_control`` (``respond(ShearStress(S0), times)``: creep) and
  ``checkpoint`` (``respond(..., checkpoint=PATH, resume=True)``: runs that a sweep
  resumes after a kill);
- methods with defaults: :meth:`Material.steady_state` (raises :class:`NotSupported` unless
  overridden), :meth:`Material.steady_states` (one :meth:`steady_state` per rate unless
  overridden; both return a :class:`SteadyState`, the second with a leading rate axis),
  :meth:`Material.closed_form_steady` (``None``: no closed form) and
  :meth:`Material.periodic_state` (the periodic response to a periodic flow,
  :mod:`rheoframe.solving.periodic`: period by period where the material can restart, else one run).

Protocols read these flags and call these methods; they never test a material's class.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import SIMPLE_SHEAR, Flow
from rheoframe.solving.periodic import PeriodicState, periodic_state, single_run

__all__ = ["Material", "SteadyState", "PeriodicState", "Capabilities", "NotSupported"]


class NotSupported(TypeError):
    """A material was asked for something it does not declare (see :class:`Capabilities`)."""


@dataclass(frozen=True)
class Capabilities:
    """What a material can do beyond ``respond(flow, times)`` from its rest state.

    Attributes
    ----------
    restart : bool
        ``respond`` accepts ``initial=`` (a state by field name) and starts from it.
    instantaneous_step : bool
        :meth:`Material.instantaneous_step` gives the exact state right after a step.
    stress_control : bool
        ``respond`` accepts a :class:`~rheoframe.flow.ShearStress` loading (creep).
    checkpoint : bool
        ``respond`` accepts the checkpoint options ``checkpoint`` (a file path, written
        during the run), ``checkpoint_interval`` (wall seconds between writes, >= 0),
        ``resume`` (``True``: continue from ``checkpoint`` where the file exists, the result
        bit for bit that of an uninterrupted run) and ``callback`` (called as
        ``callback(index, record)`` after each output).  A sweep gives every ``respond``
        call of a task such a file in its store, so a killed task resumes.
    """

    restart: bool = False
    instantaneous_step: bool = False
    stress_control: bool = False
    checkpoint: bool = False


@dataclass(frozen=True)
class SteadyState:
    """The steady state of a material under a steady flow, or one per rate.

    :meth:`Material.steady_state` gives one state; :meth:`Material.steady_states` gives
    one per rate in the same record, each array with a leading rate axis ``(n, ...)``.

    Attributes
    ----------
    stress : ndarray, shape (2, 2) or (n, 2, 2)
        Steady stress tensor.
    fields : dict of str to ndarray
        Steady state fields: scalars as 0-d arrays (``(n,)``), tensors as ``(2, 2)``
        (``(n, 2, 2)``).
    stress_error : ndarray, shape of ``stress``, optional
        Standard error of ``stress`` where it is a measured average (simulations); zeros
        (the default) for closed forms and converged integrations.
    method : str
        How it was obtained, e.g. ``"closed form"`` or ``"integration"``.
    info : dict
        Further run information as plain data, recorded with a flow curve (e.g. the
        strain integrated at each rate; the default :meth:`Material.steady_states`
        records each rate's ``stress_error``).
    """

    stress: np.ndarray
    fields: dict[str, np.ndarray]
    stress_error: np.ndarray = None  # type: ignore[assignment]  # zeros unless given
    method: str = "closed form"
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.stress_error is None:
            object.__setattr__(self, "stress_error", np.zeros(np.shape(self.stress)))


class Material(ABC):
    """Anything that responds to an imposed homogeneous flow.

    Subclasses implement :meth:`respond` and :attr:`parameters`, and set
    :attr:`capabilities` for each further method they implement.
    """

    #: What this material declares it can do (all off by default).
    capabilities: ClassVar[Capabilities] = Capabilities()

    @abstractmethod
    def respond(self, flow: Flow, times: np.ndarray, **options) -> Response:
        """Response to ``flow`` switched on at ``t = 0`` from the material's rest state.

        Parameters
        ----------
        flow : Flow, FlowHistory or ShearStress
            The imposed loading (a stress only where ``capabilities.stress_control``).
        times : ndarray, shape (n,)
            Increasing output times, ``times[0] >= 0``.
        **options
            Material-specific options (solver tolerances, seeds, ``initial`` where
            ``capabilities.restart``, ``checkpoint``, ``checkpoint_interval``, ``resume``
            and ``callback`` where ``capabilities.checkpoint``, ...).
        """

    @property
    @abstractmethod
    def parameters(self) -> dict[str, float]:
        """The parameters that define the material, by name."""

    def steady_state(self, flow: Flow, **options) -> SteadyState:
        """The steady state under the steady ``flow``; the default raises
        :class:`NotSupported` (override it to offer one).
        """
        raise NotSupported(f"{type(self).__name__} offers no steady state "
                           f"(it does not override Material.steady_state)")

    def steady_states(self, kind: str, rates, **options):
        """Steady states at each of ``rates`` under a steady flow of type ``kind``.

        The default asks :meth:`steady_state` once per rate.

        Returns
        -------
        SteadyState
            Arrays with a leading rate axis (``stress`` ``(n, 2, 2)``, fields ``(n, ...)``,
            ``stress_error`` ``(n, 2, 2)``), the first state's ``method``, and ``info``
            ``{"stress_error": (n, 2, 2) list}``.
        """
        states = [self.steady_state(Flow.of_kind(kind, float(r)), **options) for r in rates]
        error = np.stack([s.stress_error for s in states])
        return SteadyState(stress=np.stack([s.stress for s in states]),
                           fields={k: np.stack([s.fields[k] for s in states])
                                   for k in states[0].fields},
                           stress_error=error, method=states[0].method,
                           info={"stress_error": error.tolist()})

    def closed_form_steady(self, kind: str, rates: np.ndarray):
        """Exact steady states ``(stress (n, 2, 2), fields)`` under ``kind`` at ``rates``,
        or ``None`` where there is no closed form for that flow (the default).
        """
        return None

    def periodic_state(self, flow: Flow, *, cycles: int = 3, points_per_cycle: int = 256,
                       tol: float = 1e-6, method: str = "shooting", max_cycles: int = 20_000,
                       **options) -> PeriodicState:
        """The periodic response to the periodic (harmonic) ``flow``.

        A material that declares ``capabilities.restart`` is advanced period by period and
        its periodic state found by ``method`` (:func:`rheoframe.solving.periodic.periodic_state`:
        Newton shooting or plain integration, then verified); one that cannot restart is
        run once for ``cycles`` periods from rest and its last two periods compared
        (:func:`rheoframe.solving.periodic.single_run`; ``method`` and ``max_cycles`` need restarts
        and do not apply).  ``options`` go to :meth:`respond`.

        Returns
        -------
        PeriodicState
            The last period (``response[window]``), the periodicity reached and the periods
            integrated.
        """
        if self.capabilities.restart:
            return periodic_state(self, flow, cycles=cycles, points_per_cycle=points_per_cycle,
                                  tol=tol, method=method, max_cycles=max_cycles, **options)
        return single_run(self, flow, cycles=cycles, points_per_cycle=points_per_cycle, tol=tol,
                          **options)

    def instantaneous_step(self, strain: float, *, shape: tuple = SIMPLE_SHEAR,
                           initial: dict | None = None) -> dict:
        """The state right after an instantaneous step of ``strain`` (the exact limit of
        an ever faster ramp), where ``capabilities.instantaneous_step``.
        """
        raise NotSupported(f"{type(self).__name__} has no instantaneous step (no symbolic "
                           f"law to take the limit of); impose the step as a finite ramp")

