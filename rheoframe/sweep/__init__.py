"""Sweeps: one material x a cartesian parameter grid x any protocol, run on Dask distributed
into a store that survives any kill.

>>> import rheoframe.sweep as rs                                      # doctest: +SKIP
>>> sweep = rs.Sweep.from_file("spec.toml")                           # doctest: +SKIP
>>> store = sweep.run("store", workers=2)                             # doctest: +SKIP
>>> rs.open("store").to_xarray()                                      # doctest: +SKIP

See ``docs/sweeps.md``.
"""

from __future__ import annotations

import importlib

from rheoframe.sweep.registry import get_material, material_registry, register_material

#: Names loaded from their module on first use (name -> module, attribute), so that a plug-in
#: registering its materials (``from rheoframe.sweep.registry import register_material``)
#: imports nothing else here.
_LAZY = {"Sweep": ("spec", "Sweep"), "Task": ("spec", "Task"),
         "resolve_material": ("spec", "resolve_material"), "run_sweep": ("run", "run_sweep"),
         "Store": ("store", "Store"), "open": ("store", "open_store")}

__all__ = ["Sweep", "Task", "Store", "open", "run_sweep", "resolve_material",
           "register_material", "get_material", "material_registry"]


def __getattr__(name: str):
    """Load the names of ``_LAZY`` on first use."""
    if name in _LAZY:
        module, attribute = _LAZY[name]
        return getattr(importlib.import_module(f"{__name__}.{module}"), attribute)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
