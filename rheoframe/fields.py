"""Declarations a model is made of: state fields and parameters.

A :class:`~rheoframe.model.ConstitutiveModel` subclass lists these as class attributes; the
framework reads them to build the symbolic system, validate parameters and name results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Scalar", "SymmetricTensor", "Parameter"]


@dataclass(frozen=True)
class Scalar:
    """A scalar state field.

    Parameters
    ----------
    description : str
        What the field is, with units.
    reference : str, optional
        Name of a parameter to integrate the field relative to: the solver integrates
        ``field - parameter``, which keeps the difference resolved when it is tiny compared
        with the parameter (e.g. the excess perimeter ``p - p0``).
    rate_scaled : bool
        The field is an inverse time that scales with the imposed rate (a fluidity); at
        constant rate the solver integrates ``field / rate`` against strain.
    nonnegative : bool
        ``field - reference >= 0`` is an exact invariant of the law once it holds
        initially; the integrator rejects steps that break it.
    """

    description: str
    reference: str | None = None
    rate_scaled: bool = False
    nonnegative: bool = False
    name: str = ""

    def __set_name__(self, owner, name: str) -> None:
        object.__setattr__(self, "name", name)

    rank = 0


@dataclass(frozen=True)
class SymmetricTensor:
    """A symmetric 2x2 tensor state field whose law is written for its upper-convected rate.

    The model's ``evolution`` returns the objective (upper-convected) rate
    ``T^nabla = dT/dt - L T - T L^T``; the framework adds the convective terms.

    Parameters
    ----------
    description : str
        What the field is, with units.
    """

    description: str
    name: str = ""

    def __set_name__(self, owner, name: str) -> None:
        object.__setattr__(self, "name", name)

    rank = 2


@dataclass(frozen=True)
class Parameter:
    """A validated model parameter.

    Parameters
    ----------
    default : float or None
        Default value; ``None`` makes the parameter required.
    description : str
        Meaning and units.
    lower, upper : float
        Allowed range (open at the ends unless ``closed`` says otherwise).
    closed : str
        Which ends are included: ``""``, ``"lower"``, ``"upper"`` or ``"both"``.
    """

    default: float | None
    description: str
    lower: float = -math.inf
    upper: float = math.inf
    closed: str = ""
    name: str = ""

    def __set_name__(self, owner, name: str) -> None:
        object.__setattr__(self, "name", name)

    def allowed(self) -> str:
        """The allowed range as text, e.g. ``"0 < tau_p < inf"``."""
        lo = "<=" if self.closed in ("lower", "both") else "<"
        hi = "<=" if self.closed in ("upper", "both") else "<"
        return f"{self.lower:g} {lo} {self.name} {hi} {self.upper:g}"

    def validate(self, value) -> float:
        """Return ``value`` as a float, or raise ``ValueError`` naming the parameter."""
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name} must be a real number, got {value!r}") from None
        lo_ok = x >= self.lower if self.closed in ("lower", "both") else x > self.lower
        hi_ok = x <= self.upper if self.closed in ("upper", "both") else x < self.upper
        if not (math.isfinite(x) and lo_ok and hi_ok):
            raise ValueError(f"{self.name} = {value!r} is outside the allowed range "
                             f"{self.allowed()}")
        return x
