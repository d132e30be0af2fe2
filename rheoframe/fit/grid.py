"""A protocol evaluated on the data's own grid of x values.

Protocol settings that the data determine are read from the x column: the final strain and
number of outputs of a startup, the rates of a flow curve, the frequencies or amplitudes of
a sweep, the output times of a relaxation or a creep.  The user gives the rest
(``settings``: the shear rate of a startup, the step amplitude, the creep stress, ...).

**Relaxations and creep at the data's times.**  :class:`StepStrain`, :class:`Creep` and
:class:`Cessation` compute their outputs at ``protocol.times()`` (from the step, the stress
jump or the stop).  The fit runs them at the data's own times, whatever their spacing,
through a private subclass that overrides ``times()`` only (everything else, the step, the
stress jump, the shear before the stop, is the protocol's own code); where the data start
after ``t = 0``, ``t = 0`` is prepended and dropped from the outputs.  A creep is
stress-controlled: its driver has its own integrator, and takes only the fit solver's
``rtol``.
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import rheoframe.protocols as _protocols
from rheoframe.fit.columns import AXES, result_columns

__all__ = ["protocol_class", "fittable_class", "axis_columns", "ProtocolGrid", "X_COLUMNS",
           "MEASURED_AXES", "RELAXATIONS"]

#: For each protocol, the x columns it can be tabulated against (first = preferred).
X_COLUMNS = {
    "Startup": ("strain", "time"),
    "PlanarExtension": ("strain", "time"),
    "FlowCurve": ("rate",),
    "ExtensionalFlowCurve": ("rate",),
    "FrequencySweep": ("frequency",),
    "AmplitudeSweep": ("amplitude",),
    "StepStrain": ("time",),
    "Creep": ("time",),
    "Cessation": ("time",),
}

#: Columns named like an axis that a protocol measures rather than imposes (a creep
#: measures the strain and the rate that hold the stress).
MEASURED_AXES = {"Creep": ("strain", "rate")}

#: Protocols whose outputs are at ``protocol.times()``, fitted at the data's times.
RELAXATIONS = ("StepStrain", "Creep", "Cessation")

#: Settings of a relaxation that its time column determines.
_TIME_SETTINGS = ("duration", "n", "spacing", "decades")

#: Array-valued settings that are the x column itself.
_X_SETTING = {"FlowCurve": "rates", "ExtensionalFlowCurve": "rates",
              "FrequencySweep": "frequencies", "AmplitudeSweep": "amplitudes"}


def protocol_class(name: str) -> type:
    """The protocol class called ``name``.

    Raises
    ------
    ValueError
        If no protocol has that name; the message lists the registered protocols (only
        protocols: not the result classes or functions of :mod:`rheoframe.protocols`).
    """
    known = _protocols.registry()
    if not isinstance(name, str) or name not in known:
        raise ValueError(f"unknown protocol {name!r}; protocols: {sorted(known)}")
    return known[name]


def fittable_class(name: str) -> type:
    """The protocol class called ``name``, if the fit can tabulate it against an x column.

    Raises
    ------
    ValueError
        For an unknown protocol, or one the fit cannot use (``Oscillatory``: one run, no
        x column); the message lists the fittable protocols.
    """
    cls = protocol_class(name) if name in X_COLUMNS else None
    if cls is None:
        what = (f"protocol {name!r} cannot be fitted" if name in _protocols.registry()
                else f"unknown protocol {name!r}")
        raise ValueError(f"{what}; fittable protocols: {sorted(X_COLUMNS)}")
    return cls


def axis_columns(protocol: str) -> tuple[str, ...]:
    """Column names that are axes, not observables, in data of ``protocol``.

    Every name of :data:`~rheoframe.fit.columns.AXES` except those the protocol measures
    (:data:`MEASURED_AXES`: the strain and rate of a creep).
    """
    measured = MEASURED_AXES.get(protocol, ())
    return tuple(a for a in AXES if a not in measured)


def _on_times(protocol, times: np.ndarray):
    """``protocol`` with its output times replaced by ``times`` (nothing else changes).

    A private subclass overriding ``times()``; its name starts with ``_`` so that the
    registry does not record it, then takes the protocol's own name for messages and
    ``to_dict``.
    """
    cls = type(protocol)
    frozen = np.array(times, dtype=float)
    frozen.setflags(write=False)
    sub = type(f"_{cls.__name__}AtDataTimes", (cls,),
               {"times": lambda self: frozen, "__module__": __name__,
                "__doc__": f"{cls.__name__} with its outputs at the data's times."})
    sub.__name__ = sub.__qualname__ = cls.__name__
    return sub(**{f.name: getattr(protocol, f.name) for f in dataclasses.fields(protocol)})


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
        The data's independent variable, one of ``X_COLUMNS[name]``.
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
        allowed = X_COLUMNS[self.name]
        if self.x_name not in allowed:
            raise ValueError(f"{self.name} data need an x column from {allowed}, "
                             f"got {self.x_name!r}")
        settings = dict(self.settings)
        x = self.x
        if self.name in _X_SETTING:
            key = _X_SETTING[self.name]
            if key in settings:
                raise ValueError(f"settings.{key} comes from the data's {self.x_name!r} column;"
                                 f" do not give it")
            settings[key] = x
        elif self.name in ("Startup", "PlanarExtension"):
            if "rate" not in settings:
                raise ValueError(f"{self.name} needs settings.rate (the imposed rate)")
            strain = x if self.x_name == "strain" else x * float(settings["rate"])
            for key in ("strain", "n"):
                if key in settings:
                    raise ValueError(f"settings.{key} comes from the data's {self.x_name!r} "
                                     f"column; do not give it")
            grid = _uniform_index(strain) if strain[0] >= 0 else None
            if grid is None:
                # not on a uniform grid from 0: the protocol's flow on the data's own times
                settings.update(strain=float(strain[-1]), n=2)
            else:
                settings.update(strain=float(strain[-1]), n=grid[0])
                self.index = grid[1]
        else:   # relaxations and creep: the output times are the time column
            times = self._relaxation_times(settings)
        try:
            self.protocol = cls(**settings)
        except TypeError as exc:
            raise ValueError(f"{self.name} settings {sorted(settings)}: {exc}") from None
        if self.name in RELAXATIONS:
            self.protocol = _on_times(self.protocol, times)
        self._direct = self.name in ("Startup", "PlanarExtension") and self.index is None
        params = inspect.signature(self.protocol.run).parameters
        self._takes_solver = "solver" in params or any(
            p.kind is p.VAR_KEYWORD for p in params.values())

    def _relaxation_times(self, settings: dict) -> np.ndarray:
        """The output times of a relaxation or creep (``t = 0`` prepended where the data
        start later, then dropped by :attr:`index`); fills ``duration`` and ``n``.
        """
        for key in _TIME_SETTINGS:
            if key in settings:
                raise ValueError(f"settings.{key} comes from the data's {self.x_name!r} "
                                 f"column; do not give it")
        if self.x[0] < 0:
            raise ValueError(f"{self.name} times are measured from the start of the "
                             f"relaxation or creep and must be >= 0; the first is "
                             f"{self.x[0]:g}")
        times = self.x
        if times[0] > 0:
            times = np.concatenate([[0.0], times])
            self.index = np.arange(1, times.size)
        settings.update(duration=float(times[-1]), n=int(times.size))
        return times

    def _options(self, solver) -> dict:
        """The run options that carry ``solver`` (a creep's driver takes its ``rtol``)."""
        if solver is None:
            return {}
        return {"solver": solver} if self._takes_solver else {}

    def run(self, material, solver=None) -> dict[str, np.ndarray]:
        """Columns of ``material``'s response at the data's x values."""
        kw = self._options(solver)
        if self._direct:
            rate = float(self.settings["rate"])
            times = self.x if self.x_name == "time" else self.x / rate
            result = material.respond(self.protocol.flow, times, **kw)
        else:
            result = self.protocol.run(material, **kw)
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
