"""Cessation of shear: shear at a constant rate, stop, and follow the relaxation."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow, FlowHistory
from rheoframe.validation import Real

from .base import Protocol, check_duration, check_material
from .step_strain import (
    GRID_RULES,
    check_relaxation_grid,
    last_state,
    plain_state,
    relaxation_for_data,
    relaxation_times,
)

__all__ = ["Cessation"]


@dataclass(frozen=True)
class Cessation(Protocol):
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
    :meth:`run` returns one :class:`~rheoframe.analysis.response.Response` of the relaxation:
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

    rules = {"rate": Real(0.0), "strain_before": Real(0.0, optional=True, allow_inf=True),
             **GRID_RULES}
    axes = ("time",)
    relaxation = True
    for_data = classmethod(relaxation_for_data)

    def check(self) -> None:
        """A finite shear before the stop must last a finite time, and the output grid must
        be representable (:func:`~rheoframe.protocols.step_strain.check_relaxation_grid`).
        """
        if not self.steady:
            check_duration(self.strain_before, self.rate, "strain_before")
        check_relaxation_grid(self.duration, self.n, self.spacing, self.decades)

    @property
    def steady(self) -> bool:
        """Whether the shear before the stop has reached its steady state."""
        return self.strain_before is None or math.isinf(self.strain_before)

    def times(self) -> np.ndarray:
        """Output times after the stop, shape ``(n,)``."""
        return relaxation_times(self.duration, self.n, self.spacing, self.decades)

    def to_dict(self) -> dict:
        """As :meth:`Protocol.to_dict`, with the steady start (``inf``) as ``None``."""
        out = super().to_dict()
        if self.steady:
            out["strain_before"] = None
        return out

    def _run_history(self, material, **options) -> Response:
        """Shear and relaxation as one piecewise flow, for materials that cannot restart
        from a state (simulations); needs a finite ``strain_before``.
        """
        if self.steady:
            raise ValueError(f"{type(material).__name__} cannot start from a steady state: "
                             f"give a finite strain_before")
        stop = self.strain_before / self.rate
        history = FlowHistory((Flow.simple_shear(self.rate), Flow.simple_shear(0.0)),
                              (stop, np.inf))
        with self.failures(material):
            response = material.respond(history, np.concatenate([[0.0], stop + self.times()]),
                                        **options)
        before = {"rate": self.rate, "strain": self.strain_before, "method": "startup"}
        cut = slice(1, None)
        response = dataclasses.replace(
            response, stress=response.stress[cut], time=response.time[cut] - stop,
            strain=np.zeros(self.times().size),
            fields={k: v[cut] for k, v in response.fields.items()})
        return self.finish(response, before_stop=before)

    def run(self, material, **options) -> Response:
        """Shear, stop, relax; ``options`` go to ``material.respond`` (e.g. ``solver``).

        Raises
        ------
        SolverError
            An integration failed; the message names the protocol and its parameters, the
            flow of the failing phase (rate 0: the relaxation) and the clock reached.
        """
        check_material(self, material)
        flow = Flow.simple_shear(self.rate)
        if not material.capabilities.restart:
            return self._run_history(material, **options)
        if self.steady:
            with self.failures(material, "steady state before the stop"):
                steady = material.steady_state(flow)
            state, stress, method = dict(steady.fields), steady.stress, steady.method
        else:
            with self.failures(material, "shear before the stop"):
                startup = material.respond(flow, np.array([0.0, self.strain_before / self.rate]),
                                           **options)
            state, stress, method = last_state(startup), startup.stress[-1], "startup"
        with self.failures(material, "relaxation"):
            response = material.respond(Flow.simple_shear(0.0), self.times(), initial=state,
                                        **options)
        before = {"rate": self.rate, "strain": None if self.steady else self.strain_before,
                  "method": method, "stress": np.asarray(stress, dtype=float).tolist(),
                  "fields": plain_state(state)}
        return self.finish(response, before_stop=before)
