"""Shear startup: constant-rate simple shear switched on at ``t = 0`` from rest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow
from rheoframe.validation import Flag, Integer, Real

from .base import Protocol, check_duration, check_material

__all__ = ["Startup"]


@dataclass(frozen=True)
class Startup(Protocol):
    """Shear startup at constant ``rate`` up to ``strain``, sampled at ``n`` strains.

    Parameters
    ----------
    rate : float
        Shear rate ``gd > 0`` (1/time).
    strain : float
        Final strain ``gd t_max > 0``.
    n : int
        Number of outputs, uniformly spaced in strain from 0 (``n >= 2``).
    threshold : float, optional
        If given, the first strain at which the shear stress rises through ``threshold`` is
        located (e.g. the paper's ``gamma_c`` with ``threshold = 1e-5``) and reported as
        ``response.info["events"]["shear_stress"]["strain"]`` (nan if never).
    stop_at_threshold : bool
        Stop integrating at the threshold (later outputs are nan).

    Examples
    --------
    >>> import rheoframe as rf
    >>> r = rf.protocols.Startup(rate=1e-3, strain=10.0, n=201).run(
    ...     rf.models.TissueModel(p0=3.7))
    >>> r.shear_stress.shape
    (201,)
    """

    rate: float
    strain: float
    n: int = 2001
    threshold: float | None = None
    stop_at_threshold: bool = False

    rules = {"rate": Real(0.0), "strain": Real(0.0), "n": Integer(2),
             "threshold": Real(optional=True), "stop_at_threshold": Flag()}

    def check(self) -> None:
        """Check the settings together: ``stop_at_threshold`` needs a ``threshold``."""
        if self.stop_at_threshold and self.threshold is None:
            raise ValueError("stop_at_threshold needs a threshold")
        check_duration(self.strain, self.rate)

    @property
    def flow(self) -> Flow:
        """The imposed flow, simple shear at ``rate``."""
        return Flow.simple_shear(self.rate)

    def times(self) -> np.ndarray:
        """Output times ``linspace(0, strain, n) / rate``, shape ``(n,)``."""
        return np.linspace(0.0, self.strain, self.n) / self.rate

    def run(self, material, **options) -> Response:
        """Run on any material (``respond(flow, times, **options)``)."""
        check_material(self, material)
        if self.threshold is not None:
            options.setdefault("events", {"shear_stress": self.threshold})
            options.setdefault("stop_at_event", self.stop_at_threshold)
        with self.failures(material):
            response = material.respond(self.flow, self.times(), **options)
        return self.finish(response)
