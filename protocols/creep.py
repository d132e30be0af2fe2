"""Creep: a shear stress switched on at ``t = 0`` from rest and held; the strain follows."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rheoframe.response import Response

from .step_strain import check_grid, relaxation_times

__all__ = ["Creep"]


@dataclass(frozen=True)
class Creep:
    """Stress-controlled simple shear, ``Sigma_xy(t) = stress`` for ``t > 0`` from rest.

    The shear rate is the unknown that holds the stress (:func:`rheoframe.creep.creep`): at
    ``t = 0+`` the material takes the exact instantaneous step strain ``g0`` that raises the
    stress to ``stress``, then creeps.  Continuum models only (the rate is found from the
    model's derived equations).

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
    :meth:`run` returns a :class:`~rheoframe.response.Response` with ``strain`` the total
    strain ``gamma(t)`` (jump included) and, in ``info``, ``"rate"`` (``gd(t)``, 1/time),
    ``"compliance"`` (``J(t) = gamma(t) / S0``, 1/stress), ``"step_strain"`` (``g0``),
    ``"constraint_error"`` (the achieved ``max |Sigma_xy - S0| / S0``) and ``"protocol"``;
    :meth:`rate` and :meth:`compliance` give them as arrays.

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

    def __post_init__(self) -> None:
        if not (np.isfinite(self.stress) and self.stress > 0):
            raise ValueError(f"stress = {self.stress!r} must be a finite number > 0 (the "
                             f"response to -S0 is the mirror image)")
        check_grid(self.duration, self.n, self.spacing, self.decades)

    def times(self) -> np.ndarray:
        """Output times, shape ``(n,)``, from the stress jump."""
        return relaxation_times(self.duration, int(self.n), self.spacing, self.decades)

    def rate(self, response: Response) -> np.ndarray:
        """Shear rate ``gd(t)`` (1/time) of a response of :meth:`run`, shape ``(n,)``."""
        return np.asarray(response.info["rate"])

    def compliance(self, response: Response) -> np.ndarray:
        """Creep compliance ``J(t) = gamma(t) / S0`` (1/stress), shape ``(n,)``."""
        return response.strain / self.stress

    def _describe(self) -> dict:
        return {"name": "Creep", "stress": self.stress, "duration": self.duration,
                "n": int(self.n), "spacing": self.spacing, "decades": self.decades}

    def run(self, material, **options) -> Response:
        """Creep of ``material``; ``options`` go to :func:`rheoframe.creep.creep`
        (``rtol``, ``method``, ``max_rate``).

        Raises
        ------
        TypeError
            If ``material`` is not a continuum model.
        CreepError
            If the material cannot support the stress at ``t = 0+`` or at a later time, or
            the integration fails; the message names this protocol and the time reached.
        """
        from rheoframe.creep import creep
        from rheoframe.model import ConstitutiveModel

        if not isinstance(material, ConstitutiveModel):
            raise TypeError(f"Creep needs a continuum model (the rate that holds the stress "
                            f"comes from its equations), got {type(material).__name__}")
        response = creep(material, self.stress, self.times(), label=repr(self), **options)
        return dataclasses.replace(response,
                                   info={**response.info, "protocol": self._describe()})
