"""A protocol evaluated on the data's own grid of x values.

Protocol settings that the data determine are read from the x column: the final strain and
number of outputs of a startup, the rates of a flow curve, the frequencies or amplitudes of
a sweep, the duration and number of outputs of a relaxation.  The user gives the rest
(``settings``: the shear rate of a startup, the step amplitude, ...).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import rheoframe.protocols as _protocols

from .columns import result_columns

__all__ = ["protocol_class", "ProtocolGrid", "X_COLUMNS"]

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

#: Array-valued settings that are the x column itself.
_X_SETTING = {"FlowCurve": "rates", "ExtensionalFlowCurve": "rates",
              "FrequencySweep": "frequencies", "AmplitudeSweep": "amplitudes"}


def protocol_class(name: str) -> type:
    """The protocol class called ``name`` (``ValueError`` listing the known ones)."""
    getter = getattr(_protocols, "get", None)
    if getter is not None:
        try:
            return getter(name)
        except (KeyError, ValueError):
            pass
    cls = getattr(_protocols, name, None) if name in _protocols.__all__ else None
    if cls is None:
        raise ValueError(f"unknown protocol {name!r}; known: {sorted(_protocols.__all__)}")
    return cls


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
        cls = protocol_class(self.name)
        allowed = X_COLUMNS.get(self.name)
        if allowed is None:
            raise ValueError(f"protocol {self.name!r} cannot be fitted yet; fittable: "
                             f"{sorted(X_COLUMNS)}")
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
        else:   # relaxations: duration and n from the time column
            settings.setdefault("duration", float(x[-1]))
            settings.setdefault("n", int(x.size))
        try:
            self.protocol = cls(**settings)
        except TypeError as exc:
            raise ValueError(f"{self.name} settings {sorted(settings)}: {exc}") from None
        self._direct = self.name in ("Startup", "PlanarExtension") and self.index is None
        params = inspect.signature(self.protocol.run).parameters
        self._takes_solver = "solver" in params or any(
            p.kind is p.VAR_KEYWORD for p in params.values())

    def run(self, material, solver=None) -> dict[str, np.ndarray]:
        """Columns of ``material``'s response at the data's x values."""
        kw = {"solver": solver} if solver is not None and self._takes_solver else {}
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
