"""The one interface every protocol meets: a material answers a deformation history.

A *material* is anything with ``respond(flow, times) -> Response``: the continuum
:class:`~rheoframe.model.ConstitutiveModel` subclasses answer by integrating their evolution
law, the vertex model by simulation.  A material may also offer ``steady_state(flow)``
(a closed form, or a measured average) that :class:`~rheoframe.protocols.FlowCurve` uses.
Protocols never look further inside a material than this.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from .flow import Flow
from .response import Response

__all__ = ["Material", "SteadyState", "restartable"]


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
    """Anything that responds to an imposed homogeneous flow."""

    @abstractmethod
    def respond(self, flow: Flow, times: np.ndarray, **options) -> Response:
        """Response to ``flow`` switched on at ``t = 0`` from the material's rest state.

        Parameters
        ----------
        flow : Flow
            The imposed flow.
        times : ndarray, shape (n,)
            Increasing output times, ``times[0] >= 0``.
        **options
            Material-specific options (solver tolerances, seeds, ...).
        """

    @property
    @abstractmethod
    def parameters(self) -> dict[str, float]:
        """The parameters that define the material, by name."""


def restartable(material) -> bool:
    """Whether ``material.respond`` can start from a given state (``initial=...``).

    Continuum models can; simulations (the vertex model) start from their own rest state, so
    protocols give them one piecewise flow (:class:`~rheoframe.flow.FlowHistory`) instead of
    chained phases.
    """
    return "initial" in inspect.signature(material.respond).parameters
