"""The protocol contract: one base class, one ``run`` signature, one validation, a registry.

Every protocol is a frozen dataclass that subclasses :class:`Protocol`:

- its settings are dataclass fields, each checked by the rule in ``rules`` (from
  :mod:`rheoframe.validation`) when the protocol is made, so a bad setting fails at once
  with a ``TypeError``/``ValueError`` naming it and its allowed range;
- ``run(material, **options)`` drives a :class:`~rheoframe.material.Material` and returns a
  :class:`~rheoframe.analysis.response.Result`; ``options`` go to ``material.respond``;
- ``to_dict()`` gives plain data (``{"name": "Startup", "rate": 0.001, ...}``) and
  :meth:`Protocol.from_dict` rebuilds the protocol from it, looked up by name in the
  registry (:func:`get`, :func:`registry`), so sweep and fit spec files can name protocols;
- what a fit needs is declared: :attr:`Protocol.axes` (the data columns its results can be
  tabulated against), :attr:`Protocol.measured_axes`, :attr:`Protocol.relaxation` and
  :meth:`Protocol.for_data` (the protocol built so that its outputs fall on a data set's x
  values), so :mod:`rheoframe.fit` asks the protocol and never switches on its name.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from rheoframe.material import Material
from rheoframe.plain import plain
from rheoframe.solvers import SolverError

__all__ = ["Protocol", "get", "registry", "check_material", "settings_from_data", "at_times"]

_REGISTRY: dict[str, type[Protocol]] = {}


def check_duration(strain: float, rate: float, strain_name: str = "strain") -> None:
    """``ValueError`` naming ``strain`` and ``rate`` where the duration ``strain / rate``
    overflows (both are already finite and ``> 0``).
    """
    if not math.isfinite(float(strain) / float(rate)):     # float division overflows to inf
        raise ValueError(f"{strain_name} / rate = {strain:g} / {rate:g} overflows: the run's "
                         f"duration must be a finite time (< {np.finfo(float).max:.3g})")


def settings_from_data(settings: dict, keys, x_name: str) -> None:
    """``ValueError`` if ``settings`` give any of ``keys``, which the data's ``x_name``
    column determines (for :meth:`Protocol.for_data`).
    """
    for key in keys:
        if key in settings:
            raise ValueError(f"settings.{key} comes from the data's {x_name!r} column; do not "
                             f"give it")


def at_times(protocol: Protocol, times: np.ndarray) -> Protocol:
    """``protocol`` with its output times (``times()``) replaced by ``times``, nothing else
    changed (for :meth:`Protocol.for_data` of protocols whose ``run`` outputs at
    ``self.times()``: a startup at a data set's irregular times, a relaxation).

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


def check_material(protocol: Protocol, material) -> None:
    """``TypeError`` unless ``material`` implements the material interface."""
    if not isinstance(material, Material):
        raise TypeError(f"{type(protocol).__name__}.run: material must be a "
                        f"rheoframe Material (e.g. rheoframe.models.Maxwell()), got "
                        f"{material!r} of type {type(material).__name__}")


class Protocol(ABC):
    """Base class of deformation protocols (subclasses are frozen dataclasses).

    Class attributes
    ----------------
    rules : dict of str to rule
        The check (and coercion) of each setting, e.g. ``{"rate": Real(0)}``; applied in
        ``__post_init__``.  Cross-setting checks go in :meth:`check`.
    axes : tuple of str
        The data columns a fit can tabulate this protocol's results against (``"strain"``,
        ``"time"``, ``"rate"``, ``"frequency"``, ``"amplitude"``; the first is preferred);
        empty (the default): the protocol cannot be fitted (e.g. one ``Oscillatory``).
    measured_axes : tuple of str
        Columns named like an axis that the protocol measures rather than imposes (a
        creep's ``strain`` and ``rate``): observables, not axes, in its data.
    axis_setting : str or None
        The array-valued setting that is the data's x column itself (``"rates"`` of a flow
        curve), used by the default :meth:`for_data`.
    relaxation : bool
        The outputs are times after a step, jump or stop, log-spaced over decades by
        default (a fit draws them on a log time axis where the data span decades).
    """

    rules: ClassVar[dict[str, Any]] = {}
    axes: ClassVar[tuple[str, ...]] = ()
    measured_axes: ClassVar[tuple[str, ...]] = ()
    axis_setting: ClassVar[str | None] = None
    relaxation: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.__name__.startswith("_"):
            _REGISTRY[cls.__name__] = cls

    def __post_init__(self) -> None:
        for name, rule in self.rules.items():
            object.__setattr__(self, name, rule(name, getattr(self, name)))
        self.check()

    def check(self) -> None:  # noqa: B027 (a hook with an empty default, not abstract)
        """Cross-setting checks (``ValueError`` naming the settings); override to add."""

    @abstractmethod
    def run(self, material: Material, **options):
        """Drive ``material``; ``options`` go to ``material.respond`` where they apply."""

    @classmethod
    def for_data(cls, settings: dict, x_name: str,
                 x: np.ndarray) -> tuple[Protocol, np.ndarray | None]:
        """The protocol whose :meth:`run` has outputs at a data set's x values.

        The default puts ``x`` in the setting :attr:`axis_setting`; protocols whose x column
        sets a grid (a startup's strains, a relaxation's times) override this.

        Parameters
        ----------
        settings : dict
            The settings the data do not determine (e.g. ``{"rate": 1e-3}``).
        x_name : str
            The data's x column, one of :attr:`axes`.
        x : ndarray, shape (n,)
            Its strictly increasing values.

        Returns
        -------
        protocol : Protocol
            Built from ``settings`` and ``x``.
        index : ndarray of int, shape (n,), or None
            The outputs of ``protocol.run`` at the data's x values (``None``: all of them).

        Raises
        ------
        ValueError
            If ``settings`` give what the data determine, or lack what the protocol needs.
        TypeError
            If a setting is unknown or missing.
        """
        if cls.axis_setting is None:
            raise ValueError(f"{cls.__name__} declares no axis_setting: override "
                             f"{cls.__name__}.for_data to fit it")
        settings_from_data(settings, (cls.axis_setting,), x_name)
        return cls(**settings, **{cls.axis_setting: x}), None

    def to_dict(self) -> dict[str, Any]:
        """The protocol as plain data: ``{"name": <class name>, <setting>: <value>, ...}``."""
        return dict(self._described)

    @cached_property
    def _described(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": type(self).__name__}
        for f in dataclasses.fields(self):
            out[f.name] = plain(getattr(self, f.name))
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Protocol:
        """The protocol described by ``data`` (as written by :meth:`to_dict`).

        Called on the base class, ``data["name"]`` picks the subclass from the registry;
        called on a subclass, ``name`` may be omitted.

        Raises
        ------
        TypeError
            If ``data`` is not a mapping, or names settings the protocol does not have.
        ValueError
            If the name is unknown or a setting is out of range.
        """
        if not isinstance(data, dict):
            raise TypeError(f"a protocol description must be a dict, got {data!r}")
        data = dict(data)
        name = data.pop("name", None if cls is Protocol else cls.__name__)
        if name is None:
            raise ValueError(f"a protocol description needs a 'name', one of "
                             f"{sorted(_REGISTRY)}")
        target = get(name)
        if cls is not Protocol and not issubclass(target, cls):
            raise ValueError(f"{cls.__name__}.from_dict got a description of {name}")
        known = {f.name for f in dataclasses.fields(target)}
        unknown = set(data) - known
        if unknown:
            raise TypeError(f"{name} has no setting(s) {sorted(unknown)}; settings are "
                            f"{sorted(known)}")
        return target(**data)

    def finish(self, result, *, outputs: dict | None = None, **info):
        """``result`` (a frozen result) with this protocol recorded: ``protocol`` set to
        :meth:`to_dict`, ``info["protocol"]`` to the same plus ``info`` (e.g. measured
        periodicity), and ``outputs`` added as result columns (arrays of the result's length).
        """
        described = self.to_dict()
        changes: dict[str, Any] = {"protocol": described,
                                   "info": {**result.info, **info,
                                            "protocol": {**described, **info.pop("protocol",
                                                                                 {})}}}
        if outputs:
            changes["outputs"] = {**result.outputs,
                                  **{k: np.asarray(v, dtype=float) for k, v in outputs.items()}}
        return dataclasses.replace(result, **changes)

    @contextmanager
    def failures(self, material, where: str = "") -> Iterator[None]:
        """Re-raise a ``SolverError``/``ValueError`` from inside a run with this protocol, its
        settings, the material and ``where`` (the phase) in front of the message; the type and
        the error's attributes are kept (a vertex run's ``partial`` response, a resume
        mismatch's ``differences``), so callers catch and use what the material raised.
        """
        try:
            yield
        except (SolverError, ValueError) as exc:
            message = str(exc)
            if message.startswith(type(self).__name__ + "("):
                raise
            place = f", {where}" if where else ""
            try:
                wrapped = type(exc)(f"{self.describe()} on {material!r}{place}: {message}")
            except Exception:          # an exception type with another signature
                raise exc from None
            wrapped.__dict__.update(exc.__dict__)     # e.g. a vertex run's ``partial``
            raise wrapped from None

    def describe(self) -> str:
        """``Name(setting=value, ...)`` for messages."""
        args = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items() if k != "name")
        return f"{type(self).__name__}({args})"


def get(name: str) -> type[Protocol]:
    """The protocol class registered under ``name`` (its class name)."""
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(f"unknown protocol {name!r}; protocols are {sorted(_REGISTRY)}")
    return _REGISTRY[name]


def registry() -> dict[str, type[Protocol]]:
    """Every registered protocol class by name (a copy)."""
    return dict(_REGISTRY)
