"""Declarations a model is made of: state fields and parameters.

A :class:`~rheoframe.constitutive.model.ConstitutiveModel` subclass lists these as class
attributes; the framework reads them to build the symbolic system, validate parameters and
name results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rheoframe.validation import interval, real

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

    def __get__(self, instance, owner=None):
        """On a model: its value of this parameter; on the class: this declaration."""
        if instance is None:
            return self
        return instance._values[self.name]

    def allowed(self) -> str:
        """The allowed range as text, e.g. ``"0 < tau_p < inf"``."""
        return interval(self.name, self.lower, self.upper, self.closed)

    def validate(self, value) -> float:
        """Return ``value`` as a float (:func:`rheoframe.validation.real`): ``TypeError`` for
        strings, bools and other non-numbers, ``ValueError`` outside the allowed range (NaN
        and inf included), each naming the parameter.
        """
        return real(self.name, value, self.lower, self.upper, self.closed)
