"""Planar extension: startup at constant extension rate, and the steady extensional flow curve.

The flow is ``L = diag(e, -e)`` (``v_x = e x``, ``v_y = -e y``): the Hencky strain is ``e t``
and the invariant rate ``sqrt(2 D:D) = 2 e``.  The observables are the normal-stress
difference ``N = S_xx - S_yy`` (``Response.normal_stress_difference``) and the planar
extensional viscosity

    ``eta_P = (S_xx - S_yy) / e``     (transient: ``eta_P^+(t)``, steady: ``eta_P(e)``),

whose Newtonian value is ``4 eta`` (``S = 2 eta D`` gives ``S_xx - S_yy = 4 eta e``).  The
Trouton ratio ``eta_P(e) / eta_S(2 e)``, at the same invariant rate in shear, is 4 for a
Newtonian liquid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from rheoframe.analysis.response import FlowCurveResponse, Response
from rheoframe.flow import Flow
from rheoframe.solvers import SolverError
from rheoframe.validation import Integer, Real

from .base import Protocol, check_duration, check_material
from .flow_curve import FlowCurve
from .startup import strain_grid_for_data

__all__ = ["PlanarExtension", "ExtensionalFlowCurve", "extensional_viscosity"]

KIND = "planar_extension"
VISCOSITY = "eta_P = (S_xx - S_yy) / e; Newtonian eta_P = 4 eta"


def extensional_viscosity(result: Response | FlowCurveResponse) -> np.ndarray:
    """Planar extensional viscosity ``eta_P = (S_xx - S_yy) / e``, shape ``(n,)``.

    Parameters
    ----------
    result : Response or FlowCurveResponse
        A :class:`PlanarExtension` response (transient ``eta_P^+(t)`` at its one rate) or an
        :class:`ExtensionalFlowCurve` (steady ``eta_P(e)``, one rate per row).

    Returns
    -------
    ndarray, shape (n,)
        In units of stress x time (the model's modulus times its time unit).
    """
    if result.flow.get("kind") != KIND:
        raise ValueError(f"extensional viscosity needs a {KIND} result, got flow "
                         f"{result.flow.get('kind')!r}")
    rate = result.rate if isinstance(result, FlowCurveResponse) else result.flow["rate"]
    return result.first_normal_stress_difference / rate


@dataclass(frozen=True)
class PlanarExtension(Protocol):
    """Startup of planar extension at rate ``e`` up to Hencky strain ``e t``, from rest.

    Past a model's steady-state divergence (UCM: ``e lambda >= 1/2``; the fluidity and
    tissue models: ``e >= (beta - 1)/tau0``) the stretch grows exponentially in Hencky
    strain, e.g. UCM ``S_xx ~ exp((2 - 1/(e lambda)) e t)``: the run returns that growth as
    long as it is representable and raises :class:`~rheoframe.solvers.SolverError` (naming
    the protocol, the material, the rate and the time reached) once it is not.

    Parameters
    ----------
    rate : float
        Extension rate ``e > 0`` (1/time).
    strain : float
        Final Hencky strain ``e t_max > 0``.
    n : int
        Number of outputs, uniformly spaced in Hencky strain from 0 (``n >= 2``).

    Examples
    --------
    >>> import rheoframe as rf
    >>> r = rf.protocols.PlanarExtension(rate=0.1, strain=5.0, n=51).run(rf.models.Maxwell())
    >>> eta = rf.protocols.extension.extensional_viscosity(r)    # eta_P^+(t), shape (51,)
    """

    rate: float
    strain: float
    n: int = 2001

    rules = {"rate": Real(0.0), "strain": Real(0.0), "n": Integer(2)}
    axes = ("strain", "time")

    @classmethod
    def for_data(cls, settings: dict, x_name: str,
                 x: np.ndarray) -> tuple[Protocol, np.ndarray | None]:
        """The extension at ``settings["rate"]`` with outputs at the data's Hencky strains
        or times (:func:`~rheoframe.protocols.startup.strain_grid_for_data`).
        """
        return strain_grid_for_data(cls, settings, x_name, x)

    def check(self) -> None:
        """The duration ``strain / rate`` must be a finite time."""
        check_duration(self.strain, self.rate)

    @cached_property
    def flow(self) -> Flow:
        """The planar extension flow at ``rate``."""
        return Flow.planar_extension(self.rate)

    def times(self) -> np.ndarray:
        """Output times ``linspace(0, strain, n) / rate``, shape ``(n,)`` (a fresh copy)."""
        return self._grid.copy()

    @cached_property
    def _grid(self) -> np.ndarray:
        return np.linspace(0.0, self.strain, int(self.n)) / self.rate

    def run(self, material, **options) -> Response:
        """Run on any material (``respond(flow, times, **options)``).

        Returns
        -------
        Response
            ``first_normal_stress_difference`` is ``N(t)``; the output column
            ``extensional_viscosity`` is ``eta_P^+(t)``; ``info["protocol"]`` records the
            rate, strain and convention.

        Raises
        ------
        SolverError
            If the material fails or returns a non-finite stress before ``t_max``.
        """
        check_material(self, material)
        times = self.times()
        try:
            response = material.respond(self.flow, times, **options)
            failure = None if np.all(np.isfinite(response.stress)) else "non-finite stress"
        except SolverError as exc:
            failure = str(exc)
        if failure is not None:
            reached = self._time_reached(material, times, options)
            raise SolverError(f"{self.describe()} on {material!r}: stress finite only up to time "
                              f"{reached:g} (Hencky strain {self.rate * reached:g}) of "
                              f"t_max = {times[-1]:g}, as when a stretch grows without bound "
                              f"past a steady-state divergence ({failure})") from None
        return self.finish(response, outputs={
            "extensional_viscosity": response.first_normal_stress_difference / self.rate},
            protocol={"viscosity": VISCOSITY})

    def _time_reached(self, material, times: np.ndarray, options: dict) -> float:
        """The last output time up to which ``material`` responds with a finite stress
        (bisection over the outputs; only on the failure path).
        """
        good, bad = 1, times.size          # respond(times[:good]) succeeds, [:bad] does not
        while bad - good > 1:
            mid = (good + bad) // 2
            try:
                ok = np.all(np.isfinite(material.respond(self.flow, times[:mid],
                                                         **options).stress))
            except SolverError:
                ok = False
            good, bad = (mid, bad) if ok else (good, mid)
        return float(times[good - 1])


@dataclass(frozen=True)
class ExtensionalFlowCurve(FlowCurve):
    """Steady planar extension at each of ``rates``: ``N(e)`` and ``eta_P(e)``.

    Uses the material's vectorised ``steady_states("planar_extension", rates)`` when it has
    one (closed forms where a model has them, else verified integration), else its
    ``steady_state(flow)`` per rate.  A rate at or past a steady-state divergence raises the
    model's ``ValueError`` (naming the rate and the critical rate).

    Parameters
    ----------
    rates : array_like, shape (n,)
        Extension rates ``e > 0`` (1/time).
    options : dict
        Passed to the material (e.g. ``method="integrate"``).
    """

    kind: ClassVar[str] = KIND

    def outputs(self, stress: np.ndarray) -> dict[str, np.ndarray]:
        """``extensional_viscosity`` ``eta_P(e) = (S_xx - S_yy) / e`` per rate."""
        return {"extensional_viscosity": (stress[:, 0, 0] - stress[:, 1, 1]) / self.rates}

    def run(self, material, **options) -> FlowCurveResponse:
        """Steady states of ``material``; one row per rate.

        Returns
        -------
        FlowCurveResponse
            ``first_normal_stress_difference`` is ``N(e)``; the ``extensional_viscosity``
            column is ``eta_P(e)`` (:func:`extensional_viscosity` gives the same).
        """
        return super().run(material, **options)
