"""The material registry: the short names a sweep spec may give its material.

A plug-in package registers its materials when it is imported (``models/__init__.py``:
``register_material(Maxwell)``).  The registry imports the built-in plug-in packages
(:data:`PLUG_INS`, in order) only when a name is looked up that is not registered yet, and
stops at the first that registers it: importing the core imports no plug-in
(``tests/test_imports.py``), and naming ``"Maxwell"`` does not import the vertex model.
Any other importable class is named by its path, ``"package.module:Class"``
(:func:`rheoframe.sweep.resolve_material`).
"""

from __future__ import annotations

import importlib
from typing import TypeVar

__all__ = ["PLUG_INS", "register_material", "get_material", "material_registry",
           "registered_at", "class_path"]

#: Packages that register materials when imported, imported in this order by a look-up
#: that misses.
PLUG_INS = ("rheoframe.models", "rheoframe.models.vertex")

_REGISTRY: dict[str, type] = {}

M = TypeVar("M", bound=type)


def class_path(cls: type) -> str:
    """``"package.module:Class"``, the path a task names its material by."""
    return f"{cls.__module__}:{cls.__qualname__}"


def register_material(cls: M, name: str | None = None) -> M:
    """Register the material class ``cls`` under ``name`` (default: its class name).

    Returns ``cls``, so it also decorates a class definition (``@register_material``).
    Registering a class again under its name (a module reloaded, a notebook cell run again)
    replaces the entry.

    Raises
    ------
    TypeError
        If ``cls`` is not a class.
    ValueError
        If ``name`` is not a Python identifier, or is held by a class at another path.
    """
    if not isinstance(cls, type):
        raise TypeError(f"register_material needs a class, got {cls!r}")
    name = cls.__name__ if name is None else name
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"material name {name!r} must be a Python identifier (a class "
                         f"outside the registry is named 'package.module:Class')")
    held = _REGISTRY.get(name)
    if held is not None and class_path(held) != class_path(cls):
        raise ValueError(f"material name {name!r} is taken by {class_path(held)}; register "
                         f"{class_path(cls)} under another name")
    _REGISTRY[name] = cls
    return cls


def _load(name: str | None) -> None:
    """Import the plug-in packages in order until ``name`` is registered (None: all)."""
    for package in PLUG_INS:
        if name is not None and name in _REGISTRY:
            return
        importlib.import_module(package)


def get_material(name: str) -> type:
    """The material class registered under ``name``.

    Raises
    ------
    ValueError
        If no plug-in registers ``name``; the message lists the registered names.
    """
    if not isinstance(name, str):
        raise TypeError(f"a material name must be a str, got {name!r}")
    _load(name)
    if name not in _REGISTRY:
        raise ValueError(f"unknown material {name!r}; materials are {sorted(_REGISTRY)}")
    return _REGISTRY[name]


def material_registry() -> dict[str, type]:
    """Every registered material class by name, the built-in plug-ins' included (a copy)."""
    _load(None)
    return dict(_REGISTRY)


def registered_at(path: str) -> type | None:
    """The registered class whose :func:`class_path` is ``path``, or None (nothing is
    imported: a class registered in a script or notebook is found without importing it).
    """
    for cls in _REGISTRY.values():
        if class_path(cls) == path:
            return cls
    return None
