"""Results as plain data, all meeting one contract (:class:`Result`).

Every result (transient responses, flow curves, oscillatory and sweep results) has

- ``axis``: the name of its independent variable (``"time"``, ``"rate"``, ``"frequency"``,
  ``"amplitude"``); ``result[result.axis]`` gives it;
- :meth:`~Result.columns` / :meth:`~Result.to_dataframe`: the axis and every scalar column,
  tensors flattened as ``<name>_xx``, ``<name>_xy``, ``<name>_yy``, with ``shear_stress`` and
  ``first_normal_stress_difference`` where there is a stress, and the protocol's outputs
  (``compliance``, ``relaxation_modulus``, ``storage_modulus``, ...) as real columns;
- ``info``, ``parameters``, ``model`` and ``protocol`` (the protocol's ``to_dict()``);
- :meth:`~Result.save` to a portable ``.npz`` file (arrays plus a JSON header, no pickle), and
  :func:`load`, which returns the same type with bit-for-bit equal arrays;
- :meth:`~Result.plot`.
"""

from __future__ import annotations

import importlib
import json
import zipfile
import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

__all__ = ["Result", "Response", "FlowCurveResponse", "ResultFileError", "load"]

_FORMAT = "rheoframe-result-2"
_READABLE = ("rheoframe-result-1", _FORMAT)
_TYPES: dict[str, type[Result]] = {}


class ResultFileError(ValueError):
    """A file is not a readable rheoframe result (damaged, truncated or foreign)."""


def tensor_columns(name: str, values: np.ndarray) -> dict[str, np.ndarray]:
    """Flatten an ``(n,)`` or ``(n, 2, 2)`` array into named 1-D columns."""
    values = np.asarray(values)
    if values.ndim == 1:
        return {name: values}
    return {f"{name}_xx": values[:, 0, 0], f"{name}_xy": values[:, 0, 1],
            f"{name}_yy": values[:, 1, 1]}


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in a result header")


class Result(ABC):
    """The contract every result type meets (see the module docstring); abstract.

    Subclasses set ``axis``, provide ``info``, ``parameters``, ``model`` and ``protocol``
    (fields or properties) and implement :meth:`columns`, :meth:`_payload` and
    :meth:`_restore`; they register themselves for :func:`load` by class name.
    """

    axis: ClassVar[str] = "time"

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        _TYPES[cls.__name__] = cls

    # --- what a subclass provides ----------------------------------------------------------

    @abstractmethod
    def columns(self) -> dict[str, np.ndarray]:
        """Every scalar series as a named 1-D column, the axis first."""

    @abstractmethod
    def _payload(self, prefix: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Arrays (keys under ``prefix``) and JSON metadata that :meth:`_restore` reads."""

    @classmethod
    @abstractmethod
    def _restore(cls, arrays, meta: dict, prefix: str) -> Result:
        """The result from what :meth:`_payload` wrote (arrays and metadata under
        ``prefix``).
        """

    # --- shared ------------------------------------------------------------------------------

    def __getitem__(self, name: str) -> np.ndarray:
        cols = self.columns()
        if name not in cols:
            raise KeyError(f"no column {name!r}; available: {sorted(cols)}")
        return cols[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns()

    def to_dataframe(self):
        """A :class:`pandas.DataFrame` of :meth:`columns`; ``attrs`` hold the metadata."""
        import pandas as pd

        frame = pd.DataFrame(self.columns())
        frame.attrs.update(model=self.model, parameters=dict(self.parameters),
                           protocol=self.protocol)
        return frame

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`columns` as CSV with a header row; returns the path."""
        path = Path(path)
        cols = self.columns()
        data = np.column_stack(list(cols.values()))
        np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="")
        return path

    def save(self, path: str | Path) -> Path:
        """Save to a portable ``.npz`` file (no pickle); :func:`load` reads it back."""
        path = Path(path)
        arrays, meta = self._payload("")
        header = {"format": _FORMAT, "type": type(self).__name__,
                  "module": type(self).__module__, "meta": meta}
        arrays["header"] = np.frombuffer(
            json.dumps(header, default=_json_default).encode(), dtype=np.uint8)
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        return path

    def plot(self, y: str = "shear_stress", x: str | None = None, ax=None, **kwargs):
        """Plot column ``y`` against column ``x`` (default: :attr:`axis`); returns the axes.

        ``y`` may be any name of :meth:`columns`, e.g. ``"shear_stress"``,
        ``"first_normal_stress_difference"``, a scalar field or ``"orientation_xy"``.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            ax = plt.gca()
        x = x or self.default_x
        ax.plot(self[x], self[y], **kwargs)
        ax.set_xlabel(x.replace("_", " "))
        ax.set_ylabel(y.replace("_", " "))
        return ax

    @property
    def default_x(self) -> str:
        """The column :meth:`plot` uses for ``x`` by default (the axis)."""
        return self.axis


@dataclass(frozen=True, eq=False)
class _StressResult(Result):
    """A stress history with named fields, protocol outputs and metadata."""

    stress: np.ndarray
    fields: dict[str, np.ndarray]
    parameters: dict[str, float]
    model: str
    flow: dict[str, Any]
    info: dict[str, Any] = field(default_factory=dict)
    outputs: dict[str, np.ndarray] = field(default_factory=dict)
    protocol: dict[str, Any] | None = None

    _axes: ClassVar[tuple[str, ...]] = ()

    def __getattr__(self, name: str):
        outputs = self.__dict__.get("outputs")
        if outputs and name in outputs:
            return outputs[name]
        raise AttributeError(f"{type(self).__name__} has no attribute or output {name!r}")

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.fields:
            return self.fields[name]
        if name in self.outputs:
            return self.outputs[name]
        return super().__getitem__(name)

    def __contains__(self, name: str) -> bool:
        return name in self.fields or name in self.outputs or super().__contains__(name)

    @property
    def shear_stress(self) -> np.ndarray:
        """``stress[:, 0, 1]``, shape ``(n,)``."""
        return self.stress[:, 0, 1]

    @property
    def first_normal_stress_difference(self) -> np.ndarray:
        """``N1 = S_xx - S_yy``, shape ``(n,)``."""
        return self.stress[:, 0, 0] - self.stress[:, 1, 1]

    #: Alias of :attr:`first_normal_stress_difference`.
    normal_stress_difference = first_normal_stress_difference

    def columns(self) -> dict[str, np.ndarray]:
        """Axes, ``shear_stress``, ``first_normal_stress_difference``, the stress and field
        components, then the protocol outputs.
        """
        out = {axis: getattr(self, axis) for axis in self._axes}
        out["shear_stress"] = self.shear_stress
        out["first_normal_stress_difference"] = self.first_normal_stress_difference
        out.update(tensor_columns("stress", self.stress))
        for name, values in self.fields.items():
            out.update(tensor_columns(name, values))
        for name, values in self.outputs.items():
            out.update(tensor_columns(name, values))
        return out

    def _payload(self, prefix: str):
        arrays = {f"{prefix}axis/{a}": np.asarray(getattr(self, a)) for a in self._axes}
        arrays[f"{prefix}stress"] = self.stress
        arrays.update({f"{prefix}field/{k}": v for k, v in self.fields.items()})
        arrays.update({f"{prefix}output/{k}": v for k, v in self.outputs.items()})
        meta = {"model": self.model, "parameters": self.parameters, "flow": self.flow,
                "info": self.info, "protocol": self.protocol,
                "fields": list(self.fields), "outputs": list(self.outputs)}
        return arrays, meta

    @classmethod
    def _restore(cls, arrays, meta: dict, prefix: str):
        def group(kind: str, names) -> dict:
            if names is None:           # format 1: every array of the group
                start = f"{prefix}{kind}/"
                return {k[len(start):]: arrays[k] for k in arrays if k.startswith(start)}
            return {k: arrays[f"{prefix}{kind}/{k}"] for k in names}

        axes = {a: arrays[f"{prefix}axis/{a}"] for a in cls._axes}
        return cls(stress=arrays[f"{prefix}stress"], fields=group("field", meta.get("fields")),
                   parameters=meta["parameters"], model=meta["model"], flow=meta["flow"],
                   info=meta["info"], outputs=group("output", meta.get("outputs", [])),
                   protocol=meta.get("protocol"), **axes)


@dataclass(frozen=True, eq=False)
class Response(_StressResult):
    """A transient response to a deformation history.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Output times (the axis).
    strain : ndarray, shape (n,)
        Accumulated strain at those times.
    stress : ndarray, shape (n, 2, 2)
        Stress tensor (in units of the model's modulus).
    fields : dict of str to ndarray
        State fields by name: scalars ``(n,)``, tensors ``(n, 2, 2)``.
    outputs : dict of str to ndarray
        Protocol outputs, shape ``(n,)`` each (e.g. creep ``rate`` and ``compliance``,
        ``relaxation_modulus``); also attributes, e.g. ``response.compliance``.
    parameters : dict
        The model parameters that produced the response.
    model : str
        The model's class name.
    flow : dict
        The imposed flow (``Flow.to_dict()``).
    info : dict
        Solver statistics and protocol metadata.
    protocol : dict or None
        The protocol's ``to_dict()``, where a protocol made it.
    """

    time: np.ndarray = None  # type: ignore[assignment]  # set by every constructor
    strain: np.ndarray = None  # type: ignore[assignment]

    axis: ClassVar[str] = "time"
    _axes: ClassVar[tuple[str, ...]] = ("strain", "time")

    @property
    def default_x(self) -> str:
        """Strain, the natural abscissa of a shear history."""
        return "strain"


@dataclass(frozen=True, eq=False)
class FlowCurveResponse(_StressResult):
    """Steady states as a function of rate (a flow curve).

    Attributes
    ----------
    rate : ndarray, shape (n,)
        Imposed rates (the axis).
    stress, fields, outputs, parameters, model, flow, info, protocol
        As in :class:`Response`, one entry per rate.
    """

    rate: np.ndarray = None  # type: ignore[assignment]  # set by every constructor

    axis: ClassVar[str] = "rate"
    _axes: ClassVar[tuple[str, ...]] = ("rate",)


def _damaged(path: Path, why: str) -> ResultFileError:
    return ResultFileError(f"{path}: not a readable rheoframe result file ({why}); write "
                           f"results with Result.save and read them with rheoframe.load")


def _resolve(path: Path, name: str, module: str | None) -> type[Result]:
    if name not in _TYPES and isinstance(module, str) and module.startswith("rheoframe."):
        try:
            importlib.import_module(module)
        except ImportError:
            pass
    if name not in _TYPES:
        raise _damaged(path, f"unknown result type {name!r}")
    return _TYPES[name]


def load(path: str | Path) -> Result:
    """Load a result written by :meth:`Result.save`; the same type, equal arrays.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ResultFileError
        (a ``ValueError``) If the file is empty, truncated, damaged, not an ``.npz`` or an
        ``.npz`` that rheoframe did not write; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such result file")
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise _damaged(path, "a bare array, not an .npz archive")
        with data:
            if "header" not in data.files:
                raise _damaged(path, "an .npz archive without a rheoframe header")
            arrays = {k: data[k] for k in data.files}
    except ResultFileError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError,
            UnicodeDecodeError) as exc:
        reason = "empty file" if path.stat().st_size == 0 else (
            f"damaged or not an .npz archive: {type(exc).__name__}")
        raise _damaged(path, reason) from None
    try:
        header = json.loads(bytes(arrays.pop("header")).decode())
        fmt = header.get("format")
    except (ValueError, UnicodeDecodeError, AttributeError):
        raise _damaged(path, "unreadable header") from None
    if fmt not in _READABLE:
        raise _damaged(path, f"format {fmt!r}, expected one of {_READABLE}")
    if fmt == "rheoframe-result-1":        # flat header of the first format
        header = {"type": header.get("type"), "meta": {**header, "fields": None,
                                                        "outputs": []}}
    cls = _resolve(path, header.get("type"), header.get("module"))
    try:
        return cls._restore(arrays, header["meta"], "")
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise _damaged(path, f"missing or inconsistent entry {exc}") from None
