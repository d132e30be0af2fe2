"""Results as plain data: transient responses and steady flow curves.

Both carry the arrays a run produced, the parameters and the flow that made them, and solver
statistics.  They round-trip through a portable ``.npz`` file (arrays plus a JSON header, no
pickle), convert to a :class:`pandas.DataFrame` and plot themselves.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

__all__ = ["Response", "FlowCurveResponse", "load"]

_FORMAT = "rheoframe-result-1"


def _tensor_columns(name: str, values: np.ndarray) -> dict[str, np.ndarray]:
    """Flatten an ``(n,)`` or ``(n, 2, 2)`` array into named columns."""
    if values.ndim == 1:
        return {name: values}
    return {
        f"{name}_xx": values[:, 0, 0],
        f"{name}_xy": values[:, 0, 1],
        f"{name}_yy": values[:, 1, 1],
    }


@dataclass(frozen=True, eq=False)
class _Result:
    """Shared machinery: named fields, metadata, dataframe, save/load."""

    stress: np.ndarray
    fields: dict[str, np.ndarray]
    parameters: dict[str, float]
    model: str
    flow: dict[str, Any]
    info: dict[str, Any] = field(default_factory=dict)

    _axes: ClassVar[tuple[str, ...]] = ()

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f"no field {name!r}; available: {sorted(self.fields)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.fields

    @property
    def shear_stress(self) -> np.ndarray:
        """``stress[:, 0, 1]``, shape ``(n,)``."""
        return self.stress[:, 0, 1]

    @property
    def normal_stress_difference(self) -> np.ndarray:
        """First normal-stress difference ``N1 = S_xx - S_yy``, shape ``(n,)``."""
        return self.stress[:, 0, 0] - self.stress[:, 1, 1]

    def columns(self) -> dict[str, np.ndarray]:
        """Every array as a named 1-D column (tensors as ``_xx``, ``_xy``, ``_yy``)."""
        out = {axis: getattr(self, axis) for axis in self._axes}
        out.update(_tensor_columns("stress", self.stress))
        for name, values in self.fields.items():
            out.update(_tensor_columns(name, values))
        return out

    def to_dataframe(self):
        """A :class:`pandas.DataFrame` with one column per scalar component."""
        import pandas as pd

        frame = pd.DataFrame(self.columns())
        frame.attrs.update(model=self.model, parameters=dict(self.parameters), flow=self.flow)
        return frame

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`columns` as CSV with a header row; returns the path."""
        path = Path(path)
        cols = self.columns()
        data = np.column_stack(list(cols.values()))
        np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="")
        return path

    def save(self, path: str | Path) -> Path:
        """Save to a portable ``.npz`` file (no pickle); see :func:`load`."""
        path = Path(path)
        arrays = {f"axis/{a}": getattr(self, a) for a in self._axes}
        arrays["stress"] = self.stress
        arrays.update({f"field/{k}": v for k, v in self.fields.items()})
        header = {
            "format": _FORMAT,
            "type": type(self).__name__,
            "model": self.model,
            "parameters": self.parameters,
            "flow": self.flow,
            "info": self.info,
        }
        arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    def plot(self, y: str = "shear_stress", x: str | None = None, ax=None, **kwargs):
        """Plot ``y`` against ``x`` (default: the first axis); returns the axes.

        ``y`` may be ``"shear_stress"``, ``"normal_stress_difference"``, a scalar field
        name, or a tensor component such as ``"orientation_xy"``.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            ax = plt.gca()
        x = x or self._axes[0]
        ax.plot(self._column(x), self._column(y), **kwargs)
        ax.set_xlabel(x.replace("_", " "))
        ax.set_ylabel(y.replace("_", " "))
        return ax

    def _column(self, name: str) -> np.ndarray:
        if name in ("shear_stress", "normal_stress_difference"):
            return getattr(self, name)
        cols = self.columns()
        if name not in cols:
            raise KeyError(f"no column {name!r}; available: {sorted(cols)}")
        return cols[name]


@dataclass(frozen=True, eq=False)
class Response(_Result):
    """A transient response to a deformation history.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Output times.
    strain : ndarray, shape (n,)
        Accumulated strain at those times.
    stress : ndarray, shape (n, 2, 2)
        Stress tensor (in units of the model's modulus).
    fields : dict of str to ndarray
        State fields by name: scalars ``(n,)``, tensors ``(n, 2, 2)``.
    parameters : dict
        The model parameters that produced the response.
    model : str
        The model's class name.
    flow : dict
        The imposed flow (``Flow.to_dict()``).
    info : dict
        Solver statistics and protocol metadata.
    """

    time: np.ndarray = None
    strain: np.ndarray = None

    _axes: ClassVar[tuple[str, ...]] = ("strain", "time")


@dataclass(frozen=True, eq=False)
class FlowCurveResponse(_Result):
    """Steady states as a function of rate (a flow curve).

    Attributes
    ----------
    rate : ndarray, shape (n,)
        Imposed rates.
    stress, fields, parameters, model, flow, info
        As in :class:`Response`, one entry per rate.
    """

    rate: np.ndarray = None

    _axes: ClassVar[tuple[str, ...]] = ("rate",)


_TYPES = {cls.__name__: cls for cls in (Response, FlowCurveResponse)}


def load(path: str | Path) -> Response | FlowCurveResponse:
    """Load a result written by ``save``."""
    with np.load(Path(path), allow_pickle=False) as data:
        header = json.loads(bytes(data["header"]).decode())
        if header.get("format") != _FORMAT:
            raise ValueError(f"{path}: not a rheoframe result file")
        cls = _TYPES[header["type"]]
        kwargs = {k[5:]: data[k] for k in data.files if k.startswith("axis/")}
        fields = {k[6:]: data[k] for k in data.files if k.startswith("field/")}
        return cls(
            stress=data["stress"],
            fields=fields,
            parameters=header["parameters"],
            model=header["model"],
            flow=header["flow"],
            info=header["info"],
            **kwargs,
        )
