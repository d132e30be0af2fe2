"""A protocol evaluated on the data's own grid of x values.

Protocol settings that the data determine are read from the x column: the final strain and
number of outputs of a startup, the rates of a flow curve, the frequencies or amplitudes of
a sweep, the output times of a relaxation or a creep.  The user gives the rest
(``settings``: the shear rate of a startup, the step amplitude, the creep stress, ...).

The fit knows no protocol by name: each protocol declares what a fit needs
(:class:`~rheoframe.protocols.Protocol`: ``axes``, the x columns it can be tabulated
against; ``measured_axes``; ``relaxation``; ``for_data``, the protocol built so that its
outputs fall on the data's x values), so a new protocol is fittable once it declares them.
Relaxations and creep run at the data's own times, whatever their spacing (where the data
start after ``t = 0``, ``t = 0`` is prepended and dropped from the outputs); a creep is
stress-controlled, and its driver takes only the fit solver's ``rtol``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rheoframe.fit.columns import AXES, result_columns

if TYPE_CHECKING:
    from rheoframe.protocols import Protocol

__all__ = ["protocol_class", "fittable_class", "x_columns", "axis_columns", "is_relaxation",
           "ProtocolGrid", "X_COLUMNS", "MEASURED_AXES", "RELAXATIONS"]


def _registry() -> dict[str, type[Protocol]]:
    from rheoframe.protocols import registry

    return registry()


class _Declared(Mapping):
    """A read-only table derived from the registered protocols' declarations, read on every
    access (so a protocol defined later is in it).
    """

    def __init__(self, entry: Callable[[type[Protocol]], Any]) -> None:
        self._entry = entry

    def _table(self) -> dict[str, Any]:
        return {name: entry for name, cls in _registry().items()
                if cls.axes and (entry := self._entry(cls))}

    def __getitem__(self, name: str):
        return self._table()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._table())

    def __len__(self) -> int:
        return len(self._table())

    def __repr__(self) -> str:
        return repr(self._table())


#: For each fittable protocol, the x columns it can be tabulated against (first =
#: preferred): its declared ``axes``.
X_COLUMNS: Mapping[str, tuple[str, ...]] = _Declared(lambda cls: cls.axes)

#: Columns named like an axis that a protocol measures rather than imposes (a creep
#: measures the strain and the rate that hold the stress): its ``measured_axes``.
MEASURED_AXES: Mapping[str, tuple[str, ...]] = _Declared(lambda cls: cls.measured_axes)

#: Protocols whose outputs are times after a step, jump or stop (``relaxation``), by name
#: (each to its ``axes``).
RELAXATIONS: Mapping[str, tuple[str, ...]] = _Declared(
    lambda cls: cls.axes if cls.relaxation else ())


def protocol_class(name: str) -> type[Protocol]:
    """The protocol class called ``name``.

    Raises
    ------
    ValueError
        If no protocol has that name; the message lists the registered protocols (only
        protocols: not the result classes or functions of :mod:`rheoframe.protocols`).
    """
    known = _registry()
    if not isinstance(name, str) or name not in known:
        raise ValueError(f"unknown protocol {name!r}; protocols: {sorted(known)}")
    return known[name]


def fittable_class(name: str) -> type[Protocol]:
    """The protocol class called ``name``, if the fit can tabulate it against an x column
    (it declares ``axes``).

    Raises
    ------
    ValueError
        For an unknown protocol, or one the fit cannot use (``Oscillatory``: one run, no
        x column); the message lists the fittable protocols.
    """
    cls = _registry().get(name) if isinstance(name, str) else None
    if cls is None or not cls.axes:
        what = (f"protocol {name!r} cannot be fitted" if cls is not None
                else f"unknown protocol {name!r}")
        raise ValueError(f"{what}; fittable protocols: {sorted(X_COLUMNS)}")
    return cls


def x_columns(protocol: str) -> tuple[str, ...]:
    """The x columns data of ``protocol`` can be tabulated against (first = preferred);
    empty for an unknown or unfittable protocol.
    """
    return X_COLUMNS.get(protocol, ()) if isinstance(protocol, str) else ()


def axis_columns(protocol: str) -> tuple[str, ...]:
    """Column names that are axes, not observables, in data of ``protocol``.

    Every name of :data:`~rheoframe.fit.columns.AXES` except those the protocol measures
    (its ``measured_axes``: the strain and rate of a creep).
    """
    measured = MEASURED_AXES.get(protocol, ())
    return tuple(a for a in AXES if a not in measured)


def is_relaxation(protocol: str) -> bool:
    """Whether data of ``protocol`` are times after a step, jump or stop."""
    return protocol in RELAXATIONS


@dataclass
class ProtocolGrid:
    """A protocol built so that its outputs include the data's x values.

    Parameters
    ----------
    name : str
        Protocol name (``"Startup"``, ``"FlowCurve"``, ...).
    settings : dict
        The settings the data do not determine (e.g. ``{"rate": 1e-3}`` for a startup).
    x_name : str
        The data's independent variable, one of the protocol's ``axes``.
    x : ndarray, shape (n,)
        Increasing x values.
    """

    name: str
    settings: dict
    x_name: str
    x: np.ndarray
    protocol: Any = field(init=False)
    index: np.ndarray | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        cls = fittable_class(self.name)
        if self.x_name not in cls.axes:
            raise ValueError(f"{self.name} data need an x column from {cls.axes}, "
                             f"got {self.x_name!r}")
        try:
            self.protocol, self.index = cls.for_data(dict(self.settings), self.x_name, self.x)
        except TypeError as exc:
            raise ValueError(f"{self.name} settings {sorted(self.settings)}: {exc}") from None

    def run(self, material, solver=None) -> dict[str, np.ndarray]:
        """Columns of ``material``'s response at the data's x values (``solver`` goes to
        the protocol's run: a creep's driver takes its ``rtol``).
        """
        result = self.protocol.run(material, **({} if solver is None else {"solver": solver}))
        cols = result_columns(result)
        if self.index is not None:
            cols = {k: v[self.index] for k, v in cols.items()}
        return cols

    def check_axis(self, cols: dict[str, np.ndarray], source: str) -> None:
        """``ValueError`` if the protocol's x values are not the data's."""
        got = cols.get(self.x_name)
        if got is None or got.shape != self.x.shape or not np.allclose(
                got, self.x, rtol=1e-8, atol=1e-12 * abs(self.x[-1])):
            raise ValueError(f"{source}: the {self.name} outputs do not fall on the data's "
                             f"{self.x_name!r} values; check the protocol settings "
                             f"{self.settings}")
