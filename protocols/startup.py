"""Shear startup: constant-rate simple shear switched on at ``t = 0`` from rest."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow
from rheoframe.validation import Flag, Integer, Real

from .base import Protocol, at_times, check_duration, check_material, settings_from_data

__all__ = ["Startup", "strain_grid_for_data"]


def _uniform_index(x: np.ndarray) -> tuple[int, np.ndarray] | None:
    """``(n, idx)`` with ``x == linspace(0, x[-1], n)[idx]``, or None if x is not on such
    a grid (to a relative 1e-9) with ``n <= 10 len(x) + 1000``.
    """
    if x.size < 2 or x[-1] <= 0:
        return None
    step = np.min(np.diff(x))
    for k in range(1, 11):
        idx = np.rint(x / (step / k))
        if idx[-1] < 1 or idx[-1] > 10 * x.size + 1000:
            return None
        h = x[-1] / idx[-1]
        if np.allclose(idx * h, x, rtol=1e-9, atol=1e-12 * x[-1]):
            return int(idx[-1]) + 1, idx.astype(int)
    return None


def strain_grid_for_data(cls: type, settings: dict, x_name: str,
                         x: np.ndarray) -> tuple[Protocol, np.ndarray | None]:
    """:meth:`Protocol.for_data` of a startup at constant rate (``rate``, ``strain``,
    ``n``; outputs ``linspace(0, strain, n) / rate``), from ``strain`` or ``time`` data.

    Where the data's strains lie on a uniform grid from 0 (to a relative 1e-9, with at most
    ``10 len(x) + 1000`` points), the protocol runs on that grid and ``index`` picks the
    data's points; otherwise it runs at the data's own times (:func:`at_times`).

    Raises
    ------
    ValueError
        Without ``settings["rate"]``, or where ``settings`` give ``strain`` or ``n``.
    """
    if "rate" not in settings:
        raise ValueError(f"{cls.__name__} needs settings.rate (the imposed rate)")
    rate = float(settings["rate"])
    strain = x if x_name == "strain" else x * rate
    settings_from_data(settings, ("strain", "n"), x_name)
    grid = _uniform_index(strain) if strain[0] >= 0 else None
    if grid is None:        # not on a uniform grid from 0: the flow at the data's own times
        protocol = cls(**settings, strain=float(strain[-1]), n=2)
        return at_times(protocol, x if x_name == "time" else x / rate), None
    return cls(**settings, strain=float(strain[-1]), n=grid[0]), grid[1]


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
    axes = ("strain", "time")

    @classmethod
    def for_data(cls, settings: dict, x_name: str,
                 x: np.ndarray) -> tuple[Protocol, np.ndarray | None]:
        """The startup at ``settings["rate"]`` with outputs at the data's strains or times
        (:func:`strain_grid_for_data`).
        """
        return strain_grid_for_data(cls, settings, x_name, x)

    def check(self) -> None:
        """Check the settings together: ``stop_at_threshold`` needs a ``threshold``."""
        if self.stop_at_threshold and self.threshold is None:
            raise ValueError("stop_at_threshold needs a threshold")
        check_duration(self.strain, self.rate)

    @cached_property
    def flow(self) -> Flow:
        """The imposed flow, simple shear at ``rate``."""
        return Flow.simple_shear(self.rate)

    def times(self) -> np.ndarray:
        """Output times ``linspace(0, strain, n) / rate``, shape ``(n,)`` (a fresh copy)."""
        return self._grid.copy()

    @cached_property
    def _grid(self) -> np.ndarray:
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
