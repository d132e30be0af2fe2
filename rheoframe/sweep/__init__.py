"""Sweeps: one material x a cartesian parameter grid x any protocol, run on Dask distributed
into a store that survives any kill.

>>> import rheoframe.sweep as rs                                      # doctest: +SKIP
>>> sweep = rs.Sweep.from_file("spec.toml")                           # doctest: +SKIP
>>> store = sweep.run("store", workers=2)                             # doctest: +SKIP
>>> rs.open("store").to_xarray()                                      # doctest: +SKIP

See ``docs/sweeps.md``.
"""

from rheoframe.sweep.run import run_sweep
from rheoframe.sweep.spec import MATERIALS, Sweep, Task, resolve_material
from rheoframe.sweep.store import Store
from rheoframe.sweep.store import open_store as open

__all__ = ["Sweep", "Task", "Store", "open", "run_sweep", "MATERIALS", "resolve_material"]

