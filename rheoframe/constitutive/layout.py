"""One state layout: named fields <-> the flat vector a solver integrates.

A state is a dict by field name: scalars (floats) and symmetric 2x2 tensors.  A
:class:`StateLayout` lists the vector's entries in order, each one scalar field (stored as
``(field - reference) / rate**rate_power``), one tensor component, or the clock ``time``
(a state of harmonic systems).  Tensor components not in the layout (pruned, identically
zero) unpack as zeros.  Every mapping between fields and vectors in rheoframe (integration,
steady states, the instantaneous step, creep, periodic shooting) goes through this one.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rheoframe.constitutive.unknowns import COMPONENTS, Variable

__all__ = ["StateLayout"]


@dataclass(frozen=True)
class StateLayout:
    """The order and scaling of the entries of a state vector.

    Attributes
    ----------
    variables : tuple of Variable
        The entries, in order.
    ranks : dict of str to int
        Every field of the state (0: scalar, 2: symmetric tensor), including fields whose
        components are all pruned.
    """

    variables: tuple[Variable, ...]
    ranks: dict[str, int]

    @classmethod
    def of(cls, variables: Iterable, ranks: dict[str, int]) -> StateLayout:
        """From :class:`~rheoframe.constitutive.unknowns.Variable` entries or their dicts (as
        stored in a compiled system).
        """
        entries = tuple(v if isinstance(v, Variable) else Variable(**v) for v in variables)
        return cls(entries, dict(ranks))

    @classmethod
    def of_state(cls, state: dict) -> StateLayout:
        """Every component of ``state``, unscaled: scalars, then ``xx, xy, yy`` of tensors,
        in the state's order.
        """
        entries, ranks = [], {}
        for name, value in state.items():
            if np.ndim(value) == 0:
                entries.append(Variable(name))
                ranks[name] = 0
            else:
                entries += [Variable(name, comp) for comp in COMPONENTS]
                ranks[name] = 2
        return cls(tuple(entries), ranks)

    @cached_property
    def _plan(self) -> tuple[dict, dict, dict]:
        """Where :meth:`unpack` finds each field: per tensor its ``(column, row, col)``
        entries, per scalar ``(column, reference, rate_power)`` (the last entry of a field
        wins, as in a plain loop), and per tensor with all three components the columns of
        its ``xx, xy, yx, yy`` entries (one gather).
        """
        tensors: dict[str, list[tuple[int, int, int]]] = {}
        scalars: dict[str, tuple[int, str | None, int]] = {}
        for k, v in enumerate(self.variables):
            if v.field == "time":
                continue
            if v.component is not None:
                i, j = COMPONENTS[v.component]
                tensors.setdefault(v.field, []).append((k, i, j))
            else:
                scalars[v.field] = (k, v.reference, v.rate_power)
        gathers = {}
        for name, entries in tensors.items():
            column = {(i, j): k for k, i, j in entries}
            if len(column) == 3 and len(entries) == 3:
                gathers[name] = np.array([column[0, 0], column[0, 1], column[0, 1],
                                          column[1, 1]])
        return tensors, scalars, gathers

    @property
    def size(self) -> int:
        """Number of entries."""
        return len(self.variables)

    def labels(self) -> list[str]:
        """Entry labels, e.g. ``["perimeter", "orientation_xy"]``."""
        return [v.label for v in self.variables]

    def pack(self, state: dict, parameters: dict | None = None, rate: float = 1.0,
             time: float = 0.0) -> np.ndarray:
        """The vector, shape ``(size,)``, of a physical ``state``."""
        y = np.empty(self.size)
        for k, v in enumerate(self.variables):
            if v.field == "time":
                y[k] = time
            elif v.component is not None:
                y[k] = np.asarray(state[v.field])[COMPONENTS[v.component]]
            else:
                ref = parameters[v.reference] if v.reference else 0.0  # type: ignore[index]
                y[k] = (float(state[v.field]) - ref) / rate ** v.rate_power
        return y

    def unpack(self, Y: np.ndarray, parameters: dict | None = None,
               rate: float = 1.0) -> dict:
        """Named fields of vectors ``Y``.

        ``Y`` of shape ``(n, size)`` gives scalars ``(n,)`` and tensors ``(n, 2, 2)``;
        ``Y`` of shape ``(size,)`` gives one state: floats and ``(2, 2)`` arrays.
        """
        Y = np.asarray(Y, dtype=float)
        single = Y.ndim == 1
        Y2 = Y[None, :] if single else Y
        n = Y2.shape[0]
        tensors, scalars, gathers = self._plan
        fields: dict[str, np.ndarray] = {}
        for name, rank in self.ranks.items():
            if name in gathers:
                fields[name] = Y2[:, gathers[name]].reshape(n, 2, 2)
            elif rank == 2:
                T = np.zeros((n, 2, 2))
                if name in tensors:
                    for k, i, j in tensors[name]:       # strided copies, no fancy indexing
                        T[:, i, j] = Y2[:, k]
                    T[:, 1, 0] = T[:, 0, 1]
                fields[name] = T
            elif name not in scalars:
                fields[name] = np.zeros(n)
        for name, (k, reference, power) in scalars.items():
            ref = parameters[reference] if reference else 0.0  # type: ignore[index]
            fields[name] = ref + (Y2[:, k] if power == 0 else rate ** power * Y2[:, k])
        if single:
            return {k: (float(v[0]) if v.ndim == 1 else v[0]) for k, v in fields.items()}
        return fields
