"""Creep: a shear stress switched on at ``t = 0`` from rest and held; the strain follows."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import ShearStress
from rheoframe.material import NotSupported
from rheoframe.validation import Real

from .base import Protocol, check_material
from .step_strain import (
    GRID_RULES,
    check_relaxation_grid,
    relaxation_for_data,
    relaxation_times,
)

__all__ = ["Creep"]


@dataclass(frozen=True)
class Creep(Protocol):
    """Stress-controlled simple shear, ``Sigma_xy(t) = stress`` for ``t > 0`` from rest.

    The material is asked for ``respond(ShearStress(stress), times)``: the shear rate is the
    unknown that holds the stress (continuum models: :func:`rheoframe.solving.creep.creep`); at
    ``t = 0+`` the material takes the exact instantaneous step strain ``g0`` that raises the
    stress to ``stress``, then creeps.  Materials with ``capabilities.stress_control`` only.

    Parameters
    ----------
    stress : float
        Imposed shear stress ``S0 > 0`` (stress units).
    duration : float
        Length of the creep ``> 0`` (time).
    n : int
        Number of outputs ``>= 2`` (see :func:`~rheoframe.protocols.step_strain.relaxation_times`).
    spacing : {"log", "linear"}
        Output grid: ``t = 0+`` then log-spaced over ``decades`` decades up to ``duration``
        (default), or uniform.
    decades : float
        Span of the log grid.

    Notes
    -----
    :meth:`run` returns a :class:`~rheoframe.analysis.response.Response` with ``strain`` the total
    strain ``gamma(t)`` (jump included), the output columns ``rate`` (``gd(t)``, 1/time) and
    ``compliance`` (``J(t) = gamma(t) / S0``, 1/stress), also ``response.rate`` and
    ``response.compliance``, and in ``info`` ``"step_strain"`` (``g0``),
    ``"constraint_error"`` (the achieved ``max |Sigma_xy - S0| / S0``) and ``"protocol"``.

    Examples
    --------
    >>> import rheoframe as rf
    >>> creep = rf.protocols.Creep(stress=0.5, duration=10.0, n=41)
    >>> r = creep.run(rf.models.Maxwell(modulus=1.0, relaxation_time=1.0))
    >>> round(float(creep.compliance(r)[-1]), 8)       # J = 1/G + t/(G lambda)
    11.0
    """

    stress: float
    duration: float
    n: int = 201
    spacing: str = "log"
    decades: float = 6.0

    rules = {"stress": Real(0.0), **GRID_RULES}
    axes = ("time",)
    measured_axes = ("strain", "rate")    # what holds the stress is measured
    relaxation = True
    for_data = classmethod(relaxation_for_data)

    def check(self) -> None:
        """The output grid must be representable
        (:func:`~rheoframe.protocols.step_strain.check_relaxation_grid`).
        """
        check_relaxation_grid(self.duration, self.n, self.spacing, self.decades)

    def times(self) -> np.ndarray:
        """Output times, shape ``(n,)``, from the stress jump."""
        return relaxation_times(self.duration, self.n, self.spacing, self.decades)

    def rate(self, response: Response) -> np.ndarray:
        """Shear rate ``gd(t)`` (1/time) of a response of :meth:`run`, shape ``(n,)``."""
        return response.outputs["rate"]

    def compliance(self, response: Response) -> np.ndarray:
        """Creep compliance ``J(t) = gamma(t) / S0`` (1/stress), shape ``(n,)``."""
        return response.strain / self.stress

    def run(self, material, **options) -> Response:
        """Creep of ``material``; ``options`` go to ``material.respond`` (continuum models:
        ``solver``, whose method (a :class:`~rheoframe.solvers.Scipy` one) or ``rtol`` set
        the integration: :func:`rheoframe.solving.creep.respond_to_stress`).

        Raises
        ------
        TypeError
            If ``material`` does not declare ``capabilities.stress_control``.
        CreepError
            If the material cannot support the stress at ``t = 0+`` or at a later time, or
            the integration fails; the message names this protocol and the time reached.
        """
        check_material(self, material)
        if not material.capabilities.stress_control:
            raise NotSupported(f"{self.describe()}: {type(material).__name__} cannot hold an "
                               f"imposed stress (capabilities.stress_control is False)")
        with self.failures(material):
            response = material.respond(ShearStress(self.stress), self.times(), **options)
        return self.finish(response, outputs={"compliance": self.compliance(response)})
