"""Shear startup: constant-rate simple shear switched on at ``t = 0`` from rest."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rheoframe.flow import Flow
from rheoframe.response import Response

__all__ = ["Startup"]


@dataclass(frozen=True)
class Startup:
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

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"rate = {self.rate!r} must be a finite number > 0")
        if not (np.isfinite(self.strain) and self.strain > 0):
            raise ValueError(f"strain = {self.strain!r} must be a finite number > 0")
        if int(self.n) != self.n or self.n < 2:
            raise ValueError(f"n = {self.n!r} must be an integer >= 2")
        if self.stop_at_threshold and self.threshold is None:
            raise ValueError("stop_at_threshold needs a threshold")

    @cached_property
    def flow(self) -> Flow:
        """The imposed flow, simple shear at ``rate``."""
        return Flow.simple_shear(self.rate)

    @cached_property
    def _times(self) -> np.ndarray:
        times = np.linspace(0.0, self.strain, int(self.n)) / self.rate
        times.setflags(write=False)
        return times

    def times(self) -> np.ndarray:
        """Output times ``linspace(0, strain, n) / rate`` (read-only)."""
        return self._times

    def run(self, material, **options) -> Response:
        """Run on any material (``respond(flow, times, **options)``)."""
        if self.threshold is not None:
            options.setdefault("events", {"shear_stress": self.threshold})
            options.setdefault("stop_at_event", self.stop_at_threshold)
        response = material.respond(self.flow, self.times(), **options)
        response.info["protocol"] = {"name": "Startup", "rate": self.rate,
                                     "strain": self.strain, "n": int(self.n),
                                     "threshold": self.threshold}
        return response
