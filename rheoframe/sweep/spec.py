"""What a sweep is: a material (class and fixed settings) x a cartesian grid x a protocol.

A spec is plain data (the TOML tables ``[material]``, ``[grid]``, ``[protocol]``), and every
task of its grid is plain data too (:class:`Task`: class path, parameters, protocol dict),
so tasks travel to Dask workers by value and workers find the material by name.

Grid axes are material parameters (``seed`` is an axis like any other) or, written
``protocol.<setting>`` (a ``[grid.protocol]`` table in TOML), protocol settings.
"""

from __future__ import annotations

import hashlib
import importlib
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rheoframe.plain import plain
from rheoframe.sweep.registry import class_path, get_material, material_registry, registered_at

__all__ = ["Sweep", "Task", "resolve_material"]

_PROTOCOL_AXIS = "protocol."
_SCALARS = (bool, int, float, str)


def resolve_material(name: str) -> type:
    """The material class named ``name``: a name of the material registry
    (:func:`~rheoframe.sweep.registry.material_registry`) or ``"package.module:Class"``.

    Raises
    ------
    ValueError
        If ``name`` is neither a registered name nor an importable ``module:Class``.
    """
    module_name, sep, qualname = name.partition(":")
    if not sep:
        try:
            return get_material(name)
        except ValueError:
            pass
    if not sep or not module_name or not qualname:
        raise ValueError(
            f"material model = {name!r} must be one of {sorted(material_registry())} or "
            f"'package.module:Class'"
        )
    registered = registered_at(name)
    if registered is not None:
        return registered
    try:
        obj: Any = importlib.import_module(module_name)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"material model = {name!r}: cannot import {name!r} ({exc})") from None
    if not isinstance(obj, type):
        raise ValueError(f"material model = {name!r}: {name!r} is not a class")
    return obj


def build_protocol(settings: dict):
    """The protocol described by ``settings`` (``{"name": ..., **settings}``), through
    :meth:`rheoframe.protocols.Protocol.from_dict`.
    """
    from rheoframe.protocols import Protocol

    return Protocol.from_dict(dict(settings))


def canonical_protocol(settings: dict) -> dict:
    """``settings`` validated and completed with the protocol's defaults (``to_dict()``)."""
    return plain(build_protocol(settings).to_dict())


def content_hash(data: dict) -> str:
    """SHA-256 (hex, 32 characters) of ``data`` as canonical JSON."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _version() -> str:
    import rheoframe

    return rheoframe.__version__


@dataclass(frozen=True)
class Task:
    """One point of a sweep's grid: everything a worker needs, as plain data.

    Attributes
    ----------
    index : tuple of int
        Position in the grid, one index per axis (grid order is C order over the axes).
    point : dict
        The grid values of this task, by axis name.
    model : str
        The material class as ``"module:Class"``.
    parameters : dict
        Keyword arguments of the material: fixed settings plus this point's material axes.
    protocol : dict
        The protocol as ``to_dict()`` gives it, with this point's ``protocol.*`` axes applied.
    version : str
        The rheoframe version that makes the result.
    """

    index: tuple[int, ...]
    point: dict[str, Any]
    model: str
    parameters: dict[str, Any]
    protocol: dict[str, Any]
    version: str

    @property
    def key(self) -> str:
        """Content hash of (material, parameters, protocol, rheoframe version)."""
        return content_hash({"model": self.model, "parameters": self.parameters,
                             "protocol": self.protocol, "rheoframe": self.version})

    def material_class(self) -> type:
        """The material class (imported by name)."""
        return resolve_material(self.model)

    def build_material(self):
        """A fresh material instance for this task."""
        return self.material_class()(**self.parameters)

    def build_protocol(self):
        """A fresh protocol instance for this task."""
        return build_protocol(self.protocol)


@dataclass(frozen=True)
class Sweep:
    """A material x a cartesian parameter grid x a protocol.

    Parameters
    ----------
    material : str
        A registered name (``"VertexModel"``, ``"TissueModel"``, ``"Maxwell"``,
        ``"FluidityMaxwell"`` or one given to :func:`~rheoframe.sweep.register_material`)
        or ``"package.module:Class"`` (a :class:`~rheoframe.material.Material`).
    grid : dict of str to list
        Axis name -> values (non-empty, distinct scalars).  Names are material keyword
        arguments (e.g. ``p0``, ``seed``) or ``"protocol.<setting>"``.  Tasks are the
        cartesian product in C order (the last axis fastest).  An empty grid is one task.
    protocol : dict or Protocol
        ``{"name": "Startup", "rate": 1e-3, ...}`` as ``Protocol.to_dict()`` gives it, or a
        protocol instance.
    settings : dict, optional
        Fixed keyword arguments of the material (e.g. ``n_cells``); none may also be an axis.

    Examples
    --------
    >>> sweep = Sweep("Maxwell", grid={"tau": [0.5, 1.0, 2.0]},
    ...               protocol={"name": "Startup", "rate": 1.0, "strain": 2.0, "n": 11})
    >>> len(sweep.tasks())
    3
    """

    material: str
    grid: dict[str, list] = field(default_factory=dict)
    protocol: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.material, str):
            raise TypeError(f"material must be a str, got {type(self.material).__name__}")
        protocol = self.protocol
        if not isinstance(protocol, dict):
            if not hasattr(protocol, "to_dict"):
                raise TypeError("protocol must be a dict or a Protocol with to_dict()")
            protocol = protocol.to_dict()
        if "name" not in protocol:
            raise ValueError("protocol needs a 'name' (e.g. name = \"Startup\")")
        if not isinstance(self.grid, dict) or not isinstance(self.settings, dict):
            raise TypeError("grid and settings must be dicts")
        grid = {}
        for axis, values in self.grid.items():
            values = plain(values)
            if not isinstance(values, list) or not values:
                raise ValueError(f"grid axis {axis!r} must be a non-empty list of values")
            if not all(isinstance(v, _SCALARS) for v in values):
                raise ValueError(f"grid axis {axis!r}: values must be numbers, strings or bools")
            if len(set(values)) != len(values):
                raise ValueError(f"grid axis {axis!r} has repeated values {values}")
            if axis in self.settings:
                raise ValueError(f"{axis!r} is both a fixed material setting and a grid axis")
            if axis.startswith(_PROTOCOL_AXIS):
                name = axis[len(_PROTOCOL_AXIS):]
                if not name or name == "name":
                    raise ValueError(f"grid axis {axis!r}: name a protocol setting")
            grid[axis] = values
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "protocol", plain(dict(protocol)))
        object.__setattr__(self, "settings", plain(dict(self.settings)))
        self.material_class()                       # unknown material: fail now

    # -- construction from files ---------------------------------------------------------
    @classmethod
    def from_dict(cls, spec: dict) -> Sweep:
        """From the spec's tables: ``{"material": {"model": ..., **settings}, "grid": ...,
        "protocol": ...}`` (a ``grid["protocol"]`` sub-table gives ``protocol.*`` axes).
        """
        unknown = set(spec) - {"material", "grid", "protocol"}
        if unknown:
            raise ValueError(f"unknown spec tables {sorted(unknown)}; "
                             "expected [material], [grid], [protocol]")
        for table in ("material", "protocol"):
            if not isinstance(spec.get(table), dict):
                raise ValueError(f"the spec needs a [{table}] table")
        settings = dict(spec["material"])
        if "model" not in settings:
            raise ValueError("[material] needs model = \"VertexModel\" (or another material)")
        model = settings.pop("model")
        grid = dict(spec.get("grid", {}))
        nested = grid.pop("protocol", None)
        if nested is not None:
            if not isinstance(nested, dict):
                raise ValueError("grid.protocol must be a table of protocol settings")
            grid.update({_PROTOCOL_AXIS + k: v for k, v in nested.items()})
        return cls(model, grid=grid, protocol=dict(spec["protocol"]), settings=settings)

    @classmethod
    def from_file(cls, path: str | Path) -> Sweep:
        """Read a TOML spec file (see :meth:`from_dict` and ``docs/sweeps.md``)."""
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                spec = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: invalid TOML ({exc})") from None
        try:
            return cls.from_dict(spec)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"{path}: {exc}") from None

    def to_dict(self) -> dict:
        """The spec as plain data; ``Sweep.from_dict(s.to_dict()) == s``."""
        grid: dict[str, Any] = {k: v for k, v in self.grid.items()
                                if not k.startswith(_PROTOCOL_AXIS)}
        nested = {k[len(_PROTOCOL_AXIS):]: v for k, v in self.grid.items()
                  if k.startswith(_PROTOCOL_AXIS)}
        if nested:
            grid["protocol"] = nested
        return {"material": {"model": self.material, **self.settings}, "grid": grid,
                "protocol": dict(self.protocol)}

    def run(self, store: str | Path, **options: Any):
        """Run the sweep into ``store``; see :func:`rheoframe.sweep.run_sweep` for ``options``
        (``workers=N`` or ``scheduler="tcp://host:port"``, ``progress``, ``retry_failed``,
        ``checkpoint_interval``, ``numba_threads``).  Returns the :class:`Store`.
        """
        from rheoframe.sweep.run import run_sweep

        return run_sweep(self, store, **options)

    # -- tasks -----------------------------------------------------------------------------
    def material_class(self) -> type:
        """The material class."""
        return resolve_material(self.material)

    @property
    def axes(self) -> tuple[str, ...]:
        """Grid axis names, in order."""
        return tuple(self.grid)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values per axis."""
        return tuple(len(v) for v in self.grid.values())

    def tasks(self) -> list[Task]:
        """Every task of the grid, in grid order (C order, the last axis fastest).

        Each task's protocol is validated here, by the protocol's own checks (bad settings
        raise ``TypeError``/``ValueError`` prefixed with the grid point, before anything
        runs).
        """
        model = class_path(self.material_class())
        version = _version()
        tasks = []
        for index in itertools.product(*(range(n) for n in self.shape)):
            point = {axis: self.grid[axis][i] for axis, i in zip(self.axes, index, strict=True)}
            parameters = dict(self.settings)
            protocol = dict(self.protocol)
            for axis, value in point.items():
                if axis.startswith(_PROTOCOL_AXIS):
                    protocol[axis[len(_PROTOCOL_AXIS):]] = value
                else:
                    parameters[axis] = value
            try:
                protocol = canonical_protocol(protocol)
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"grid point {point}: {exc}") from None
            tasks.append(Task(index=index, point=point, model=model, parameters=parameters,
                              protocol=protocol, version=version))
        return tasks

    def validate(self) -> list[Task]:
        """The tasks, after building every task's material and protocol once.

        Raises
        ------
        TypeError, ValueError
            The material's or protocol's own error for the first bad task, prefixed with its
            grid point, before anything runs.
        """
        tasks = self.tasks()
        for task in tasks:
            try:
                task.build_material()
                task.build_protocol()
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"grid point {task.point}: {exc}") from None
        return tasks

    def difference(self, other: Sweep) -> str | None:
        """Why ``other`` cannot share a store with this sweep, or None if it can.

        It can when material, settings and protocol are equal and ``other``'s grid has the same
        axes, each holding at least this grid's values (it extends the sweep).
        """
        if resolve_material(other.material) is not self.material_class():
            return f"material {other.material!r} differs from {self.material!r}"
        if other.settings != self.settings:
            return f"material settings {other.settings} differ from {self.settings}"
        if other.protocol != self.protocol:
            return f"protocol {other.protocol} differs from {self.protocol}"
        if other.axes != self.axes:
            return f"grid axes {list(other.axes)} differ from {list(self.axes)}"
        for axis, values in self.grid.items():
            missing = [v for v in values if v not in other.grid[axis]]
            if missing:
                return f"grid axis {axis!r} drops values {missing} held by the store"
        return None
