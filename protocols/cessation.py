"""Cessation of shear: shear at a constant rate, stop, and follow the relaxation."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from rheoframe.flow import Flow, FlowHistory
from rheoframe.material import restartable
from rheoframe.response import Response
from rheoframe.solvers import SolverError

from .step_strain import check_grid, plain_state, relaxation_times

__all__ = ["Cessation"]


@dataclass(frozen=True)
class Cessation:
    """Shear at ``rate`` from rest for ``strain_before`` (or to the steady state), then stop.

    Parameters
    ----------
    rate : float
        Shear rate before the stop, ``gd > 0`` (1/time).
    strain_before : float or None
        Strain sheared from rest before the stop, ``> 0``; ``None`` or ``inf`` starts from
        the steady state, ``material.steady_state(Flow.simple_shear(rate))``.
    duration : float
        Length of the relaxation after the stop ``> 0`` (time).
    n : int
        Number of outputs ``>= 2``.
    spacing : {"log", "linear"}, decades : float
        Output grid, as in :func:`~rheoframe.protocols.step_strain.relaxation_times`
        (default: ``t = 0`` then log-spaced over 6 decades up to ``duration``).

    Notes
    -----
    :meth:`run` returns one :class:`~rheoframe.response.Response` of the relaxation:
    ``time`` and ``strain`` are measured from the stop (the strain stays 0), and
    ``info["before_stop"]`` holds the state at the stop: ``rate``, ``strain``
    (``None`` for the steady state), ``method`` (``"startup"`` or the steady state's method),
    ``stress`` (2x2 list) and ``fields`` (by name; tensors as nested lists).

    Examples
    --------
    >>> import rheoframe as rf
    >>> r = rf.protocols.Cessation(rate=0.5, strain_before=None, duration=5.0, n=11).run(
    ...     rf.models.Maxwell())
    >>> round(float(r.shear_stress[0]), 12)
    0.5
    """

    rate: float
    strain_before: float | None
    duration: float
    n: int = 201
    spacing: str = "log"
    decades: float = 6.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"rate = {self.rate!r} must be a finite number > 0")
        if self.strain_before is not None and not (self.strain_before > 0):
            raise ValueError(f"strain_before = {self.strain_before!r} must be > 0, inf or "
                             f"None (steady state)")
        check_grid(self.duration, self.n, self.spacing, self.decades)

    @property
    def steady(self) -> bool:
        """Whether the shear before the stop has reached its steady state."""
        return self.strain_before is None or math.isinf(self.strain_before)

    def times(self) -> np.ndarray:
        """Output times after the stop, shape ``(n,)``."""
        return relaxation_times(self.duration, int(self.n), self.spacing, self.decades)

    def _describe(self) -> dict:
        return {"name": "Cessation", "rate": self.rate,
                "strain_before": None if self.steady else self.strain_before,
                "duration": self.duration, "n": int(self.n), "spacing": self.spacing,
                "decades": self.decades}

    def _run_history(self, material, **options) -> Response:
        """Shear and relaxation as one piecewise flow, for materials that cannot restart
        from a state (simulations); needs a finite ``strain_before``."""
        if self.steady:
            raise ValueError(f"{type(material).__name__} cannot start from a steady state: "
                             f"give a finite strain_before")
        stop = self.strain_before / self.rate
        history = FlowHistory((Flow.simple_shear(self.rate), Flow.simple_shear(0.0)),
                              (stop, np.inf))
        response = material.respond(history, np.concatenate([[0.0], stop + self.times()]),
                                    **options)
        before = {"rate": self.rate, "strain": self.strain_before, "method": "startup"}
        cut = slice(1, None)
        return dataclasses.replace(
            response, stress=response.stress[cut], time=response.time[cut] - stop,
            strain=np.zeros(self.times().size),
            fields={k: v[cut] for k, v in response.fields.items()},
            info={**response.info, "protocol": self._describe(), "before_stop": before})

    def run(self, material, **options) -> Response:
        """Shear, stop, relax; ``options`` go to ``material.respond`` (e.g. ``solver``).

        Raises
        ------
        SolverError
            An integration failed; the message names the protocol and its parameters, the
            flow of the failing phase (rate 0: the relaxation) and the clock reached.
        """
        flow = Flow.simple_shear(self.rate)
        if not restartable(material):
            return self._run_history(material, **options)
        try:
            if self.steady:
                steady = material.steady_state(flow)
                state, stress, method = dict(steady.fields), steady.stress, steady.method
            else:
                startup = material.respond(flow, np.array([0.0, self.strain_before / self.rate]),
                                           **options)
                state = {name: startup[name][-1] for name in startup.fields}
                stress, method = startup.stress[-1], "startup"
            response = material.respond(Flow.simple_shear(0.0), self.times(), initial=state,
                                        **options)
        except SolverError as exc:
            raise SolverError(f"{self!r}: {exc}") from None
        before = {"rate": self.rate, "strain": None if self.steady else self.strain_before,
                  "method": method, "stress": np.asarray(stress, dtype=float).tolist(),
                  "fields": plain_state(state)}
        return dataclasses.replace(response, info={**response.info, "protocol": self._describe(),
                                                   "before_stop": before})
