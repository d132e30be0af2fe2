"""Explicit, bounded memo tables (no unbounded growth), and the per-object caches.

A :class:`BoundedMemo` maps a hashable key to a computed value and keeps at most
``maxsize`` entries, dropping the least recently used.  Each table is a named module-level
object, so what is remembered, and how much, is visible and can be cleared.  These are all
the in-process memos of the core (the code cache on disk is :mod:`rheoframe.cache`):

- ``rheoframe.constitutive.codegen._MEMO``
  (:data:`~rheoframe.constitutive.codegen.MEMO_SIZE` = 64 entries): key
  ``(model class, flow name, flow shape, clock, pruned set, waveform)``, value the
  ``CompiledSystem`` and the ``Bindings`` its cache key was computed through (used only
  while ``Bindings.unchanged()``).
- :data:`rheoframe.solving.bind.REST_STATES` (256): key the model (immutable; hashes by class and
  parameter values), value its validated rest state.
- :data:`rheoframe.solving.bind.LAYOUTS` (512): key ``(model class, CompiledSystem.key)``, value the
  ``StateLayout``.
- :data:`rheoframe.solving.step.STEP_SYSTEMS` (64): key ``(model class, flow shape)``, value the
  ``StepSystem`` (the instantaneous-step limit).
- :data:`rheoframe.solving.sensitivity.SENSITIVITY_SYSTEMS` (32): key the pattern of
  ``_MEMO`` plus the parameters differentiated, value the augmented ``CompiledSystem`` and
  its ``Bindings`` (as ``_MEMO``).

Besides these tables, some frozen objects keep what they derive from their own settings
alone, in their instance ``__dict__`` (so it lives and dies with the object, and a copy by
:func:`dataclasses.replace` starts without it):

- protocols: ``flow`` (a :class:`functools.cached_property`), the output-time grid
  ``_grid`` (``times()`` returns a copy of it) and ``_described`` (``to_dict()`` returns a
  copy);
- solvers: ``_memo`` (:func:`rheoframe.solvers._memo`): :class:`~rheoframe.solvers.Auto`'s
  chosen method and description, and the compiled kernels' setting tuples per
  ``CompiledSystem.key``; :meth:`~rheoframe.solvers.Solver.bounded` drops it from its copy;
- ``CompiledSystem`` and ``StateLayout``: cached properties of their own structure.

None of them changes a number: each holds what would be computed again, from the same
inputs, on a miss.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["BoundedMemo"]


class BoundedMemo:
    """A least-recently-used table of at most ``maxsize`` entries.

    Parameters
    ----------
    name : str
        What it remembers (for ``repr``).
    maxsize : int
        Largest number of entries, ``>= 1``.
    """

    def __init__(self, name: str, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize = {maxsize!r} must be >= 1")
        self.name, self.maxsize = name, maxsize
        self._table: OrderedDict[Hashable, Any] = OrderedDict()

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """The value under ``key``, computing (and remembering) it on a miss."""
        try:
            self._table.move_to_end(key)
            return self._table[key]
        except KeyError:
            pass
        value = compute()
        self._table[key] = value
        if len(self._table) > self.maxsize:
            self._table.popitem(last=False)
        return value

    def peek(self, key: Hashable) -> Any:
        """The value under ``key`` (marked as recently used), or ``None`` on a miss."""
        if key not in self._table:
            return None
        self._table.move_to_end(key)
        return self._table[key]

    def put(self, key: Hashable, value: Any) -> None:
        """Remember ``value`` under ``key`` (replacing any entry)."""
        self._table[key] = value
        self._table.move_to_end(key)
        if len(self._table) > self.maxsize:
            self._table.popitem(last=False)

    def __len__(self) -> int:
        return len(self._table)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._table

    def clear(self) -> None:
        """Forget everything."""
        self._table.clear()

    def __repr__(self) -> str:
        return f"BoundedMemo({self.name!r}, {len(self)}/{self.maxsize} entries)"
