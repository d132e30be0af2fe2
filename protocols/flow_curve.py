"""Steady states as a function of rate: the flow curve (simple shear by default)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rheoframe.analysis.response import FlowCurveResponse
from rheoframe.validation import RealArray

from .base import Protocol, check_material

__all__ = ["FlowCurve"]


def _options(name: str, value) -> dict:
    if not isinstance(value, dict):
        raise TypeError(f"{name} must be a dict of options for the material, got {value!r}")
    return dict(value)


@dataclass(frozen=True)
class FlowCurve(Protocol):
    """Steady states of simple shear at each of ``rates``.

    Uses the material's ``steady_states(kind, rates)``, a
    :class:`~rheoframe.material.SteadyState` with one row per rate (closed forms or verified
    integration for continuum models; one ``steady_state(flow)`` per rate by default, e.g.
    simulation averages); its ``method`` and ``info`` go into the result's ``info``.

    Parameters
    ----------
    rates : array_like, shape (n,)
        Shear rates ``> 0`` (1/time), ``n >= 1``.
    options : dict
        Passed to the material (e.g. ``method="integrate"``).

    Notes
    -----
    The result's ``viscosity`` column is ``Sigma_xy / rate`` (stress x time).  A rate whose
    steady state is not representable in floating point (overflow) raises ``ValueError``
    naming it.
    """

    rates: np.ndarray
    options: dict = field(default_factory=dict)

    #: The flow pattern whose steady states are computed.
    kind: ClassVar[str] = "simple_shear"
    rules = {"rates": RealArray(0.0), "options": _options}
    axes = ("rate",)
    axis_setting = "rates"

    def outputs(self, stress: np.ndarray) -> dict[str, np.ndarray]:
        """Protocol outputs from the steady stresses ``(n, 2, 2)``."""
        return {"viscosity": stress[:, 0, 1] / self.rates}

    def run(self, material, **options) -> FlowCurveResponse:
        """Steady states of ``material``, one row per rate; ``options`` (merged over
        ``self.options``) go to ``material.steady_states``.
        """
        check_material(self, material)
        options = {**self.options, **options}
        with self.failures(material), np.errstate(over="ignore", invalid="ignore"):
            steady = material.steady_states(self.kind, self.rates, **options)
        stress, fields = np.asarray(steady.stress, dtype=float), steady.fields
        info = {"method": steady.method, **steady.info}
        finite = np.isfinite(stress).all(axis=(1, 2))
        for values in fields.values():
            finite &= np.isfinite(np.asarray(values, dtype=float)).reshape(len(finite),
                                                                            -1).all(axis=1)
        if not finite.all():
            bad = self.rates[~finite]
            raise ValueError(f"{self.describe()} on {material!r}: the steady state is not "
                             f"finite at rates {bad.tolist()} (overflow or underflow of the "
                             f"stress); use rates whose steady state is representable")
        response = FlowCurveResponse(stress=stress, fields=fields,
                                     parameters=material.parameters,
                                     model=type(material).__name__,
                                     flow={"kind": self.kind, "rate": None}, info=info,
                                     rate=np.array(self.rates))
        with np.errstate(over="ignore"):
            return self.finish(response, outputs=self.outputs(stress))
