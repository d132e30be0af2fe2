"""The on-disk cache of generated model code: keys that cannot go stale, safe concurrent
writes, a bounded size.

Each entry is one generated Python module, ``<stem>.py`` with ``stem = <prefix>_<key>``, plus
what numba and Python cache next to it in ``__pycache__``.  Three jobs, one module each:

- :mod:`~rheoframe.cache.keys`: the key, a SHA-256 over everything that can change
  the generated code (:func:`key`, :func:`fingerprint`);
- :mod:`~rheoframe.cache.store`: writes go to a temporary file in the cache directory, are
  flushed to disk and renamed into place, so readers see a whole file or none; when several
  processes miss the same entry at once, a per-entry file lock lets one of them generate it
  while the others wait and then load it; entries end with their own key, checked on load:
  a truncated or foreign file is regenerated, never trusted (:func:`cached_module`);
- :mod:`~rheoframe.cache.eviction`: at most ``$RHEOFRAME_CACHE_MAX_MB`` megabytes (default
  512); after each new entry the least recently used ones are evicted (:func:`evict`).

Where (:mod:`~rheoframe.cache.directory`): ``$RHEOFRAME_CACHE_DIR``, else
``$XDG_CACHE_HOME/rheoframe``, else ``~/.cache/rheoframe``.  ``rheoframe cache info`` and
``rheoframe cache clear`` inspect and empty it.
"""

from rheoframe.cache.directory import ENTRY_PREFIX, cache_dir
from rheoframe.cache.eviction import (
                                      DEFAULT_MAX_MB,
                                      CacheEntry,
                                      clear,
                                      describe,
                                      entries,
                                      evict,
                                      max_bytes,
)
from rheoframe.cache.keys import (
                                      Bindings,
                                      environment_digest,
                                      fingerprint,
                                      key,
                                      keyed,
                                      module_digest,
)
from rheoframe.cache.store import cached_module, write_atomic

__all__ = ["CacheEntry", "cache_dir", "max_bytes", "environment_digest", "fingerprint", "key",
           "keyed", "Bindings", "cached_module", "write_atomic", "entries", "evict", "clear",
           "describe", "DEFAULT_MAX_MB", "ENTRY_PREFIX", "module_digest"]
