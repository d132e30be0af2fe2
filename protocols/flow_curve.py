"""Steady states as a function of rate: the flow curve (simple shear by default)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rheoframe.flow import Flow
from rheoframe.response import FlowCurveResponse

__all__ = ["FlowCurve"]


@dataclass(frozen=True)
class FlowCurve:
    """Steady states of simple shear at each of ``rates``.

    Uses the material's vectorised ``steady_states(kind, rates)`` when it has one
    (closed forms, or verified integration for continuum models), else its
    ``steady_state(flow)`` per rate (e.g. simulation averages).

    Parameters
    ----------
    rates : array_like, shape (n,)
        Shear rates ``> 0`` (1/time).
    options : dict
        Passed to the material (e.g. ``method="integrate"``).
    """

    rates: np.ndarray
    options: dict = field(default_factory=dict)

    #: The flow pattern whose steady states are computed.
    kind: ClassVar[str] = "simple_shear"

    def __post_init__(self) -> None:
        rates = np.atleast_1d(np.asarray(self.rates, dtype=float))
        if rates.ndim != 1 or rates.size == 0:
            raise ValueError("rates must be a non-empty 1-D array")
        if not np.all(np.isfinite(rates) & (rates > 0)):
            raise ValueError("rates must be finite and > 0")
        object.__setattr__(self, "rates", rates)

    def _describe(self) -> dict:
        return {"name": type(self).__name__, "n": int(self.rates.size)}

    def run(self, material) -> FlowCurveResponse:
        """Steady states of ``material``; one row per rate."""
        kind = self.kind
        if hasattr(material, "steady_states"):
            stress, fields, info = material.steady_states(kind, self.rates, **self.options)
        else:
            states = [material.steady_state(Flow.of_kind(kind, r), **self.options)
                      for r in self.rates]
            stress = np.stack([s.stress for s in states])
            fields = {k: np.stack([s.fields[k] for s in states]) for k in states[0].fields}
            info = {"method": states[0].method,
                    "stress_error": np.stack([s.stress_error for s in states]).tolist()}
        info["protocol"] = self._describe()
        return FlowCurveResponse(stress=stress, fields=fields, parameters=material.parameters,
                                 model=type(material).__name__,
                                 flow={"kind": kind, "rate": None}, info=info, rate=self.rates)
