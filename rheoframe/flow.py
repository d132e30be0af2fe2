"""Homogeneous planar flows: the velocity gradient ``L(t)`` and what follows from it.

Convention (see ``docs/conventions.md``): ``L[i, j] = d v_i / d x_j``.  Simple shear with
flow direction ``x`` and gradient direction ``y`` is ``L = [[0, gd], [0, 0]]``, so
``v_x = gd * y``.  This is the convention of the paper's supplementary component equations.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from rheoframe.validation import real

__all__ = ["Loading", "Flow", "FlowHistory", "ShearStress"]

SIMPLE_SHEAR = ((0, 1), (0, 0))
PLANAR_EXTENSION = ((1, 0), (0, -1))
#: the shape constants, valid and exact: a flow built on one of them skips the checks
_CANONICAL = (SIMPLE_SHEAR, PLANAR_EXTENSION)


class Loading(ABC):
    """What a material is made to follow from ``t = 0``: a velocity gradient
    (:class:`Flow`, :class:`FlowHistory`) or a stress (:class:`ShearStress`).

    Every loading has ``control`` (``"rate"`` or ``"stress"``: what it imposes), ``shape``
    (the 2x2 velocity-gradient pattern it acts along), ``kind`` (a name) and ``to_dict()``
    (plain data for result metadata).  A material's ``respond`` takes any loading its
    ``capabilities`` allow; continuum models pick the driver by the loading's type
    (:data:`rheoframe.solving.drive.DRIVERS`).
    """

    control: ClassVar[str]

    @property
    @abstractmethod
    def kind(self) -> str:
        """The loading's name."""

    @abstractmethod
    def to_dict(self) -> dict:
        """Plain data describing the loading."""


@dataclass(frozen=True)
class Flow(Loading):
    """A homogeneous planar flow ``L(t) = rate(t) * shape``.

    The rate is constant, or harmonic, ``rate(t) = rate * cos(frequency t)`` when
    ``frequency`` is given (strain ``(rate / frequency) sin(frequency t)``).

    Parameters
    ----------
    shape : 2x2 nested tuple
        The velocity-gradient pattern, ``shape[i][j]`` multiplying ``d v_i / d x_j``.
    rate : float
        The rate ``gd`` (simple shear) or ``e`` (planar extension), in 1/time.
    name : str
        ``"simple_shear"``, ``"planar_extension"`` or a label for a custom pattern.
    frequency : float, optional
        Angular frequency (rad/time) of a harmonic rate; ``None`` for a constant rate.

    Examples
    --------
    >>> f = Flow.simple_shear(1e-3)
    >>> f.invariant_rate()
    0.001
    """

    shape: tuple
    rate: float
    name: str = "custom"
    control: ClassVar[str] = "rate"
    frequency: float | None = None

    def __post_init__(self) -> None:
        rate = real("rate", self.rate)
        if not any(self.shape is known for known in _CANONICAL):  # the constants: valid
            shape = np.asarray(self.shape, dtype=float)
            if shape.shape != (2, 2) or not np.all(np.isfinite(shape)):
                raise ValueError(f"shape must be a finite 2x2 array, got {self.shape!r}")
            if abs(shape[0, 0] + shape[1, 1]) > 1e-12 * np.abs(shape).max():
                raise ValueError("shape must be traceless (an incompressible planar flow)")
            exact = tuple(tuple(int(x) if float(x).is_integer() else float(x) for x in row)
                          for row in self.shape)
            object.__setattr__(self, "shape", exact)
        object.__setattr__(self, "rate", rate)
        if self.frequency is not None:
            object.__setattr__(self, "frequency", real("frequency", self.frequency, 0.0))

    @classmethod
    def simple_shear(cls, rate: float) -> Flow:
        """Simple shear ``v_x = rate * y`` (``L_xy = rate``)."""
        return cls(SIMPLE_SHEAR, rate, "simple_shear")

    @classmethod
    def planar_extension(cls, rate: float) -> Flow:
        """Planar extension ``v_x = rate * x``, ``v_y = -rate * y``."""
        return cls(PLANAR_EXTENSION, rate, "planar_extension")

    @classmethod
    def oscillatory_shear(cls, amplitude: float, frequency: float) -> Flow:
        """Strain-controlled oscillation ``gamma(t) = amplitude sin(frequency t)``."""
        amplitude, frequency = real("amplitude", amplitude), real("frequency", frequency, 0.0)
        return cls(SIMPLE_SHEAR, amplitude * frequency, "oscillatory_shear", frequency)

    @classmethod
    def of_kind(cls, kind: str, rate: float) -> Flow:
        """``simple_shear`` or ``planar_extension`` by name."""
        makers = {"simple_shear": cls.simple_shear, "planar_extension": cls.planar_extension}
        if kind not in makers:
            raise ValueError(f"kind must be one of {sorted(makers)}, got {kind!r}")
        return makers[kind](rate)

    def rotated(self, angle: float) -> Flow:
        """The same flow seen in a frame rotated by ``angle`` (radians): ``Q L Q^T``."""
        c, s = np.cos(angle), np.sin(angle)
        Q = np.array([[c, -s], [s, c]])
        shape = Q @ np.asarray(self.shape, dtype=float) @ Q.T
        return Flow(tuple(map(tuple, shape)), self.rate, f"{self.name} rotated {angle:g}",
                    self.frequency)

    def rate_at(self, time: np.ndarray | float) -> np.ndarray:
        """The rate at ``time``: constant, or ``rate cos(frequency t)``."""
        t = np.asarray(time, dtype=float)
        if self.frequency is None:
            return np.full_like(t, self.rate)
        return self.rate * np.cos(self.frequency * t)

    def kinks(self, start: float, stop: float) -> np.ndarray:
        """Times in ``(start, stop)`` where ``|rate(t)|`` has a kink (harmonic rate: the
        zeros of ``cos(frequency t)``), increasing; empty for a constant rate.
        """
        if self.frequency is None or self.rate == 0:
            return np.empty(0)
        half = np.pi / self.frequency
        first, last = np.floor(start / half - 0.5), np.ceil(stop / half - 0.5)
        t = (np.arange(first, last + 1) + 0.5) * half
        return t[(t > start) & (t < stop)]

    @property
    def kind(self) -> str:
        """Name of the flow, e.g. ``"simple_shear"``."""
        return self.name

    def velocity_gradient(self) -> np.ndarray:
        """``L[i, j] = d v_i / d x_j``, shape ``(2, 2)``, in 1/time."""
        return self.rate * np.asarray(self.shape, dtype=float)

    def rate_of_strain(self) -> np.ndarray:
        """``D = (L + L^T) / 2``, shape ``(2, 2)``."""
        L = self.velocity_gradient()
        return 0.5 * (L + L.T)

    def invariant_rate(self) -> float:
        """``sqrt(2 D:D)`` at peak rate: ``|gd|`` in simple shear, ``2 |e|`` in planar
        extension.
        """
        D = self.rate_of_strain()
        return float(np.sqrt(2.0 * np.sum(D * D)))

    def stretch_rate(self) -> float:
        """Largest exponential stretching rate of material lines, ``max |Re eig(L)|`` at peak
        rate (1/time): 0 in simple shear, ``|e|`` in planar extension.
        """
        (a, b), (c, d) = self.shape
        half_trace = 0.5 * (a + d)
        disc = 0.25 * (a - d) ** 2 + b * c      # eigenvalues half_trace +- sqrt(disc)
        root = math.sqrt(disc) if disc > 0 else 0.0
        return abs(self.rate) * max(abs(half_trace + root), abs(half_trace - root))

    def strain(self, time: np.ndarray | float) -> np.ndarray:
        """Accumulated strain since ``t = 0``: ``rate t``, or ``(rate/frequency) sin(wt)``
        (shear strain, or Hencky strain in extension).
        """
        t = np.asarray(time, dtype=float)
        if self.frequency is None:
            return self.rate * t
        return self.rate / self.frequency * np.sin(self.frequency * t)

    def to_dict(self) -> dict:
        """Plain-data description (for ``Response`` metadata)."""
        return {"kind": self.name, "rate": self.rate, "shape": [list(r) for r in self.shape],
                "frequency": self.frequency}


@dataclass(frozen=True)
class FlowHistory(Loading):
    """Piecewise-constant flow: ``segments[k]`` applies for ``durations[k]`` in turn.

    Parameters
    ----------
    segments : tuple of Flow
        Constant-rate flows of one velocity-gradient pattern.
    durations : tuple of float
        How long each lasts (time, ``> 0``); the last may be ``inf``.

    Examples
    --------
    A step of strain 0.5 in 0.01 time units, then rest:

    >>> h = FlowHistory((Flow.simple_shear(50.0), Flow.simple_shear(0.0)), (0.01, np.inf))
    >>> float(h.strain(1.0))
    0.5
    """

    segments: tuple
    durations: tuple
    control: ClassVar[str] = "rate"

    def __post_init__(self) -> None:
        segments, durations = tuple(self.segments), tuple(float(d) for d in self.durations)
        if not segments or len(segments) != len(durations):
            raise ValueError("segments and durations must be non-empty and of equal length")
        if any(f.frequency is not None or f.shape != segments[0].shape for f in segments):
            raise ValueError("segments must be constant-rate flows of one pattern")
        if not all(d > 0 for d in durations) or not all(np.isfinite(durations[:-1])):
            raise ValueError("durations must be > 0 (only the last may be inf)")
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "durations", durations)

    @property
    def shape(self) -> tuple:
        """Shape of the velocity gradient (shared by every segment)."""
        return self.segments[0].shape

    @property
    def kind(self) -> str:
        """``"history"``."""
        return "history"

    @property
    def frequency(self) -> None:
        """``None``: a history is piecewise constant."""
        return None

    def ends(self) -> np.ndarray:
        """End time of each segment."""
        return np.cumsum(self.durations)

    def rate_at(self, time) -> np.ndarray:
        """The rate in force at ``time``."""
        index = np.searchsorted(self.ends(), np.asarray(time, dtype=float), side="right")
        rates = np.array([f.rate for f in self.segments] + [self.segments[-1].rate])
        return rates[np.minimum(index, len(self.segments) - 1)]

    def strain(self, time) -> np.ndarray:
        """Accumulated strain since ``t = 0``."""
        t = np.asarray(time, dtype=float)
        starts = np.concatenate([[0.0], self.ends()[:-1]])
        total = np.zeros_like(t)
        for flow, start, duration in zip(self.segments, starts, self.durations, strict=True):
            total = total + flow.rate * np.clip(t - start, 0.0, duration)
        return total

    def to_dict(self) -> dict:
        """Plain data: the shape, and the rate and duration of each segment."""
        return {"kind": "history", "shape": [list(r) for r in self.shape],
                "rates": [f.rate for f in self.segments], "durations": list(self.durations)}


@dataclass(frozen=True)
class ShearStress(Loading):
    """Stress-controlled simple shear: ``Sigma_xy(t) = stress`` for ``t > 0``, from rest.

    The loading of a creep test.  The shear rate is then an unknown that the material finds
    (materials with ``capabilities.stress_control``); at ``t = 0+`` the material takes the
    instantaneous step strain that raises the stress to ``stress``.

    Parameters
    ----------
    stress : float
        Imposed shear stress ``S0 > 0`` (stress units).
    """

    stress: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "stress", real("stress", self.stress, 0.0))

    shape = SIMPLE_SHEAR
    frequency = None
    control: ClassVar[str] = "stress"

    @property
    def kind(self) -> str:
        """``"shear_stress"``: the loading is a stress, not a rate."""
        return "shear_stress"

    def to_dict(self) -> dict:
        """Plain data describing the stress loading."""
        return {"kind": "simple_shear", "rate": None, "control": "stress",
                "stress": self.stress, "shape": [list(r) for r in SIMPLE_SHEAR],
                "frequency": None}
