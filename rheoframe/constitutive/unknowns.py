"""The integrated unknowns of a derived system (no sympy needed to use them)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["COMPONENTS", "Variable"]

#: Independent components of a symmetric 2x2 tensor and their indices.
COMPONENTS = {"xx": (0, 0), "xy": (0, 1), "yy": (1, 1)}


@dataclass(frozen=True)
class Variable:
    """One integrated (or pruned) scalar unknown.

    ``field value = reference + rate**rate_power * y`` for scalars; tensor components are
    integrated as they are.  ``field == "time"`` is the clock itself, a state of
    non-autonomous (harmonic) systems.
    """

    field: str
    component: str | None = None
    reference: str | None = None
    rate_power: int = 0
    nonnegative: bool = False

    @property
    def label(self) -> str:
        """Label of the unknown, e.g. ``"orientation_xy"``."""
        return self.field if self.component is None else f"{self.field}_{self.component}"
