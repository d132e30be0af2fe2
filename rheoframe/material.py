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
  overridden) and :meth:`Material.closed_form_steady` (``None``: no closed form).

Protocols read these flags and call these methods; they never test a material's class.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import SIMPLE_SHEAR, Flow

__all__ = ["Material", "SteadyState", "Capabilities", "NotSupported"]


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
    """One steady state of a material under a steady flow.

    Attributes
    ----------
    stress : ndarray, shape (2, 2)
        Steady stress tensor.
    fields : dict of str to ndarray
        Steady state fields: scalars as 0-d arrays, tensors as ``(2, 2)``.
    stress_error : ndarray, shape (2, 2), optional
        Standard error of ``stress`` where it is a measured average (simulations); zeros
        for closed forms and converged integrations.
    method : str
        How it was obtained, e.g. ``"closed form"`` or ``"integration"``.
    """

    stress: np.ndarray
    fields: dict[str, np.ndarray]
    stress_error: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    method: str = "closed form"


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
        stress : ndarray, shape (n, 2, 2)
        fields : dict of str to ndarray
        info : dict
            ``{"method": ..., "stress_error": (n, 2, 2) list}``.
        """
        states = [self.steady_state(Flow.of_kind(kind, float(r)), **options) for r in rates]
        stress = np.stack([s.stress for s in states])
        fields = {k: np.stack([s.fields[k] for s in states]) for k in states[0].fields}
        return stress, fields, {"method": states[0].method,
                                "stress_error": np.stack([s.stress_error
                                                          for s in states]).tolist()}

    def closed_form_steady(self, kind: str, rates: np.ndarray):
        """Exact steady states ``(stress (n, 2, 2), fields)`` under ``kind`` at ``rates``,
        or ``None`` where there is no closed form for that flow (the default).
        """
        return None

    def instantaneous_step(self, strain: float, *, shape: tuple = SIMPLE_SHEAR,
                           initial: dict | None = None) -> dict:
        """The state right after an instantaneous step of ``strain`` (the exact limit of
        an ever faster ramp), where ``capabilities.instantaneous_step``.
        """
        raise NotSupported(f"{type(self).__name__} has no instantaneous step (no symbolic "
                           f"law to take the limit of); impose the step as a finite ramp")

