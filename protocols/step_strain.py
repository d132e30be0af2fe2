"""Stress relaxation after a step of shear strain: the relaxation modulus ``G(t, g0)``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rheoframe.flow import Flow, FlowHistory
from rheoframe.material import restartable
from rheoframe.response import Response
from rheoframe.solvers import SolverError

__all__ = ["StepStrain", "relaxation_times", "plain_state"]

SPACINGS = ("log", "linear")


def relaxation_times(duration: float, n: int, spacing: str = "log",
                     decades: float = 6.0) -> np.ndarray:
    """Output times of a relaxation, measured from its start.

    Parameters
    ----------
    duration : float
        Last output time ``> 0`` (time).
    n : int
        Number of outputs ``>= 2``.
    spacing : {"log", "linear"}
        ``"log"``: ``t = 0``, then ``n - 1`` times log-spaced from
        ``duration * 10**-decades`` to ``duration`` (relaxation spans decades);
        ``"linear"``: ``linspace(0, duration, n)``.
    decades : float
        Span of the log grid, ``> 0``.

    Returns
    -------
    ndarray, shape (n,)
    """
    if spacing == "linear":
        return np.linspace(0.0, duration, n)
    return np.concatenate([[0.0], np.geomspace(duration * 10.0**-decades, duration, n - 1)])


def plain_state(fields: dict) -> dict:
    """A state by field name as JSON-ready data (floats and nested lists)."""
    return {k: np.asarray(v, dtype=float).tolist() for k, v in fields.items()}


def check_grid(duration: float, n: int, spacing: str, decades: float) -> None:
    """``ValueError`` naming the first invalid argument of a relaxation grid."""
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r} must be a finite number > 0")
    if int(n) != n or n < 2:
        raise ValueError(f"n = {n!r} must be an integer >= 2")
    if spacing not in SPACINGS:
        raise ValueError(f"spacing must be one of {SPACINGS}, got {spacing!r}")
    if not (np.isfinite(decades) and decades > 0):
        raise ValueError(f"decades = {decades!r} must be a finite number > 0")


@dataclass(frozen=True)
class StepStrain:
    """Stress relaxation after a step of shear strain ``amplitude`` applied from rest.

    The step is instantaneous by default: the exact ``rate -> inf`` limit of a ramp,
    derived from the model's law by :func:`rheoframe.step.instantaneous_step` (continuum
    models only).  With ``ramp_time`` it is a finite ramp at rate ``amplitude / ramp_time``
    (any material).  The material then relaxes with no flow (``Flow.simple_shear(0.0)``).

    Parameters
    ----------
    amplitude : float
        Step strain ``g0 > 0`` (dimensionless).
    duration : float
        Length of the relaxation ``> 0`` (time).
    n : int
        Number of outputs ``>= 2`` (see :func:`relaxation_times`).
    ramp_time : float, optional
        Duration ``> 0`` of a finite ramp (time); ``None`` for the instantaneous step.
    spacing : {"log", "linear"}
        Output grid: ``t = 0`` then log-spaced over ``decades`` decades up to ``duration``
        (default), or uniform.
    decades : float
        Span of the log grid.

    Notes
    -----
    :meth:`run` returns the relaxation phase as a :class:`~rheoframe.response.Response`:
    ``time`` from the end of the step (ramp), ``strain`` the held ``g0``, and in ``info``
    ``"relaxation_modulus"`` (``G(t, g0) = Sigma_xy(t) / g0``, stress units, a list so the
    response still saves; :meth:`relaxation_modulus` gives it as an array),
    ``"step_state"`` (the state right after the step) and ``"protocol"``.

    Examples
    --------
    >>> import rheoframe as rf
    >>> step = rf.protocols.StepStrain(amplitude=0.1, duration=10.0, n=61)
    >>> r = step.run(rf.models.Maxwell())
    >>> round(float(step.relaxation_modulus(r)[0]), 12)
    1.0
    """

    amplitude: float
    duration: float
    n: int = 201
    ramp_time: float | None = None
    spacing: str = "log"
    decades: float = 6.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.amplitude) and self.amplitude > 0):
            raise ValueError(f"amplitude = {self.amplitude!r} must be a finite number > 0")
        check_grid(self.duration, self.n, self.spacing, self.decades)
        if self.ramp_time is not None and not (np.isfinite(self.ramp_time)
                                               and self.ramp_time > 0):
            raise ValueError(f"ramp_time = {self.ramp_time!r} must be a finite number > 0 "
                             f"or None (instantaneous step)")

    def times(self) -> np.ndarray:
        """Output times of the relaxation, shape ``(n,)``, from the end of the step."""
        return relaxation_times(self.duration, int(self.n), self.spacing, self.decades)

    def relaxation_modulus(self, response: Response) -> np.ndarray:
        """``G(t, g0) = Sigma_xy(t) / g0`` of a response of :meth:`run`, shape ``(n,)``."""
        return response.shear_stress / self.amplitude

    def _describe(self) -> dict:
        return {"name": "StepStrain", "amplitude": self.amplitude, "duration": self.duration,
                "n": int(self.n), "ramp_time": self.ramp_time, "spacing": self.spacing,
                "decades": self.decades}

    def _run_history(self, material, **options) -> Response:
        """Ramp and relaxation as one piecewise flow, for materials that cannot restart
        from a state (simulations)."""
        history = FlowHistory((Flow.simple_shear(self.amplitude / self.ramp_time),
                               Flow.simple_shear(0.0)), (self.ramp_time, np.inf))
        times = self.ramp_time + self.times()
        response = material.respond(history, np.concatenate([[0.0], times]), **options)
        cut = slice(1, None)
        response = dataclasses.replace(
            response, stress=response.stress[cut], time=response.time[cut] - self.ramp_time,
            strain=np.full(times.size, self.amplitude),
            fields={k: v[cut] for k, v in response.fields.items()})
        info = {**response.info, "protocol": self._describe()}
        info["relaxation_modulus"] = self.relaxation_modulus(response).tolist()
        return dataclasses.replace(response, info=info)

    def run(self, material, **options) -> Response:
        """Step, then relax; ``options`` go to ``material.respond`` (e.g. ``solver``).

        Raises
        ------
        TypeError
            Instantaneous step on a material with no symbolic law (give ``ramp_time``).
        SolverError
            An integration failed; the message names the protocol and its parameters, the
            flow of the failing phase (rate 0: the relaxation) and the clock reached.
        """
        if self.ramp_time is not None and not restartable(material):
            return self._run_history(material, **options)
        try:
            if self.ramp_time is None:
                from rheoframe.step import instantaneous_step

                state = instantaneous_step(material, self.amplitude)
            else:
                ramp = material.respond(Flow.simple_shear(self.amplitude / self.ramp_time),
                                        np.array([0.0, self.ramp_time]), **options)
                state = {name: ramp[name][-1] for name in ramp.fields}
            response = material.respond(Flow.simple_shear(0.0), self.times(), initial=state,
                                        **options)
        except SolverError as exc:
            raise SolverError(f"{self!r}: {exc}") from None
        info = {**response.info, "protocol": self._describe(), "step_state": plain_state(state),
                "relaxation_modulus": self.relaxation_modulus(response).tolist()}
        return dataclasses.replace(response, info=info,
                                   strain=np.full(response.time.size, self.amplitude))
