"""The on-disk cache of generated model code: keys that cannot go stale, safe concurrent
writes, a bounded size.

Each entry is one generated Python module, ``<stem>.py`` with ``stem = <prefix>_<key>``, plus
what numba and Python cache next to it in ``__pycache__``.  The key is a SHA-256 over
everything that can change the generated code:

- rheoframe's version and every ``.py`` file under its package roots;
- the Python, numpy, sympy, numba and llvmlite versions;
- the model class, fingerprinted recursively (:func:`fingerprint`): its methods' code,
  defaults and closure values, and every global they reach, recursing into the user's own
  helper functions, classes and modules (a script, a notebook's ``__main__``), so editing a
  module-level constant that a helper uses gives a new key;
- what the caller adds (the flow pattern, clock, pruned components, waveform).

Writes go to a temporary file in the cache directory, are flushed to disk and renamed into
place, so readers see a whole file or none.  When several processes miss the same entry at
once, a per-entry file lock lets one of them generate it while the others wait and then load
it.  Entries end with their own key, checked on load: a truncated or foreign file is
regenerated, never trusted.

Where: ``$RHEOFRAME_CACHE_DIR``, else ``$XDG_CACHE_HOME/rheoframe``, else
``~/.cache/rheoframe``.  Size: at most ``$RHEOFRAME_CACHE_MAX_MB`` megabytes (default 512);
after each new entry the least recently used ones are evicted.  ``rheoframe cache info`` and
``rheoframe cache clear`` inspect and empty it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import functools
import hashlib
import importlib.util
import os
import pickle
import sys
import sysconfig
import tempfile
import time
import types
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ._version import __version__

__all__ = ["CacheEntry", "cache_dir", "max_bytes", "environment_digest", "fingerprint", "key",
           "cached_module", "write_atomic", "entries", "evict", "clear", "describe",
           "DEFAULT_MAX_MB"]

DEFAULT_MAX_MB = 512.0
ENTRY_PREFIX = "rf_"                  # every file the cache owns starts with this
# The package roots of pyproject.toml's [tool.setuptools] package-dir (in a wheel all three
# lie under rheoframe/; in a source checkout models/ and protocols/ are beside it).  Every
# .py file below them is hashed; tests/test_cache.py checks this against pyproject.toml.
PACKAGE_ROOTS = ("rheoframe", "rheoframe.models", "rheoframe.protocols")
LIBRARIES = ("numpy", "sympy", "numba", "llvmlite")
_STALE_TMP_S = 3600.0                 # temporary files older than this are from dead writers
_PROCESS_TOKEN = os.urandom(16).hex()  # for values that cannot be fingerprinted


def cache_dir() -> Path:
    """Directory of the generated modules (created on demand).

    ``$RHEOFRAME_CACHE_DIR``, else ``$XDG_CACHE_HOME/rheoframe``, else ``~/.cache/rheoframe``.

    Raises
    ------
    OSError
        One line naming the variable, the path and the problem, e.g.
        ``NotADirectoryError("RHEOFRAME_CACHE_DIR=/tmp/x is a file, not a directory")``.
    """
    from .validation import writable_directory

    root = os.environ.get("RHEOFRAME_CACHE_DIR")
    if root:
        label = f"RHEOFRAME_CACHE_DIR={root}"
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = xdg or Path.home() / ".cache"
        root = str(Path(base) / "rheoframe")
        label = f"the cache directory {root}" + (" (from XDG_CACHE_HOME)" if xdg else "")
    return writable_directory(root, label, writable=False)


def max_bytes() -> int:
    """The size bound in bytes, from ``$RHEOFRAME_CACHE_MAX_MB`` (default 512 MB).

    Raises
    ------
    ValueError
        If the variable is set but is not a finite number > 0.
    """
    text = os.environ.get("RHEOFRAME_CACHE_MAX_MB", "")
    if not text:
        return int(DEFAULT_MAX_MB * 1e6)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value < float("inf")):
        raise ValueError(f"RHEOFRAME_CACHE_MAX_MB = {text!r} must be a finite number of "
                         f"megabytes > 0")
    return int(value * 1e6)


# --- keys ---------------------------------------------------------------------------------


def _package_files() -> list[Path]:
    roots: list[Path] = []
    for name in PACKAGE_ROOTS:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            roots.extend(Path(p).resolve() for p in spec.submodule_search_locations)
    files: set[Path] = set()
    for root in roots:
        files.update(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)
    return sorted(files)


@functools.lru_cache(maxsize=1)
def environment_digest() -> str:
    """Digest of rheoframe's version and source and of the library versions (per process)."""
    h = hashlib.sha256()
    h.update(f"rheoframe {__version__}\n{sys.implementation.name} {sys.version}\n".encode())
    for name in LIBRARIES:
        h.update(f"{name} {_library_version(name)}\n".encode())
    for path in _package_files():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


@functools.cache
def _library_version(top: str) -> str:
    """The installed version of distribution ``top`` (from its metadata, so the same whether
    or not it is imported yet), else its ``__version__``.
    """
    from importlib import metadata

    try:
        return metadata.version(top)
    except (metadata.PackageNotFoundError, ValueError):
        return str(getattr(sys.modules.get(top), "__version__", "unknown"))


@functools.cache
def _library_dirs() -> tuple[str, ...]:
    paths = sysconfig.get_paths()
    dirs = {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}
    dirs.update(p for p in sys.path if Path(p).name in ("site-packages", "dist-packages"))
    return tuple(sorted(str(Path(d).resolve()) + os.sep for d in dirs))


def _origin(module_name: str | None) -> str:
    """``"framework"`` (rheoframe, hashed as source), ``"library"`` (an installed package or
    the standard library, hashed by version) or ``"user"`` (hashed by value).
    """
    if not module_name or module_name == "__main__":    # a script or a notebook
        return "user"
    top = module_name.split(".")[0]
    if top == "rheoframe":
        return "framework"
    if top in sys.builtin_module_names or top in sys.stdlib_module_names:
        return "library"
    module = sys.modules.get(module_name) or sys.modules.get(top)
    path = getattr(module, "__file__", None)
    if path and str(Path(path).resolve()).startswith(_library_dirs()):
        return "library"
    return "user"


_CLASS_SKIP = frozenset({"__dict__", "__weakref__", "__module__", "__qualname__", "__doc__",
                         "_abc_impl", "__abstractmethods__", "__parameters__",
                         "__orig_bases__", "__static_attributes__", "__firstlineno__"})


class _Fingerprint:
    """A recursive, order-sensitive hash of Python values, code and what code reaches."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()
        self._seen: dict[int, int] = {}
        self._alive: list[object] = []       # keep ids unique while hashing
        self.opaque: list[str] = []

    def put(self, *words: object) -> None:
        for w in words:
            data = w if isinstance(w, bytes) else str(w).encode()
            self.h.update(len(data).to_bytes(8, "little"))
            self.h.update(data)

    def _enter(self, obj: object) -> bool:
        """``False`` (and a back reference hashed) if ``obj`` was seen already."""
        if id(obj) in self._seen:
            self.put("ref", self._seen[id(obj)])
            return False
        self._seen[id(obj)] = len(self._seen)
        self._alive.append(obj)
        return True

    def feed(self, obj: object, names: frozenset[str] = frozenset()) -> None:
        """Hash ``obj``; ``names`` are the names used by the code that refers to it (the
        attributes looked up on a module).
        """
        if obj is None or isinstance(obj, bool | int | float | complex | str | bytes):
            self.put(type(obj).__name__, repr(obj))
            return
        if isinstance(obj, enum.Enum):
            self.put("enum", type(obj).__module__, type(obj).__qualname__, obj.name)
            return
        if not self._enter(obj):
            return
        if isinstance(obj, types.CodeType):
            self._code(obj)
        elif isinstance(obj, staticmethod | classmethod):
            self.put(type(obj).__name__)
            self.feed(obj.__func__)
        elif isinstance(obj, property):
            self.put("property")
            for f in (obj.fget, obj.fset, obj.fdel):
                self.feed(f)
        elif isinstance(obj, functools.partial):
            self.put("partial")
            self.feed(obj.func)
            self.feed(obj.args)
            self.feed(obj.keywords)
        elif isinstance(obj, types.FunctionType):
            self._function(obj)
        elif isinstance(obj, types.MethodType):
            self.put("method")
            self.feed(obj.__func__)
            self.feed(obj.__self__)
        elif isinstance(obj, types.ModuleType):
            self._module(obj, names)
        elif isinstance(obj, type):
            self._class(obj)
        elif isinstance(obj, list | tuple):
            self.put(type(obj).__name__, len(obj))
            for item in obj:
                self.feed(item)
        elif isinstance(obj, dict | types.MappingProxyType):
            self.put("dict", len(obj))
            for k, v in obj.items():
                self.feed(k)
                self.feed(v)
        elif isinstance(obj, set | frozenset):
            self.put(type(obj).__name__, *sorted(fingerprint(item) for item in obj))
        else:
            self._value(obj)

    def _code(self, code: types.CodeType) -> None:
        self.put("code", code.co_name, code.co_argcount, code.co_posonlyargcount,
                 code.co_kwonlyargcount, code.co_flags, code.co_code, code.co_names,
                 code.co_varnames, code.co_freevars, code.co_cellvars)
        for const in code.co_consts:
            self.feed(const)

    def _function(self, fn: types.FunctionType) -> None:
        module = fn.__module__
        origin = _origin(module)
        self.put("function", module, fn.__qualname__, origin)
        if origin == "library":
            self.put(_library_version(module.split(".")[0]))
            return
        if origin == "framework":                # its source is in environment_digest
            return
        self._code(fn.__code__)
        self.feed(fn.__defaults__)
        self.feed(fn.__kwdefaults__)
        for name, cell in zip(fn.__code__.co_freevars, fn.__closure__ or (), strict=True):
            self.put("closure", name)
            try:
                self.feed(cell.cell_contents)
            except ValueError:                    # an empty cell
                self.put("empty cell")
        names = _code_names(fn.__code__)
        for name in sorted(names):
            if name in fn.__globals__:
                self.put("global", name)
                self.feed(fn.__globals__[name], names)

    def _module(self, module: types.ModuleType, names: frozenset[str]) -> None:
        origin = _origin(module.__name__)
        self.put("module", module.__name__, origin)
        if origin == "library":
            self.put(_library_version(module.__name__.split(".")[0]))
        elif origin == "user":                   # the attributes the referring code uses
            namespace = vars(module)
            for name in sorted(names):
                if name in namespace:
                    self.put("attribute", name)
                    self.feed(namespace[name], names)

    def _class(self, cls: type) -> None:
        origin = _origin(cls.__module__)
        self.put("class", cls.__module__, cls.__qualname__, origin)
        if origin == "library":
            self.put(_library_version(cls.__module__.split(".")[0]))
            return
        if origin == "framework":
            return
        for base in cls.__mro__[1:]:
            self.feed(base)
        for name, value in vars(cls).items():
            if name not in _CLASS_SKIP:
                self.put("member", name)
                self.feed(value)

    def _value(self, obj: object) -> None:
        cls = type(obj)
        module = cls.__module__ or ""
        if module.split(".")[0] == "numpy" and hasattr(obj, "dtype") and hasattr(obj,
                                                                                 "tobytes"):
            import numpy as np

            array = np.ascontiguousarray(obj)
            self.put("ndarray", array.dtype.str, array.shape, array.tobytes())
            return
        if module.split(".")[0] == "sympy":
            import sympy

            self.put("sympy", sympy.srepr(obj))
            return
        if isinstance(obj, dataclasses.Field):        # a dataclass's field declaration
            self.put("dataclass field", obj.name)
            for value in (obj.type, obj.default, obj.default_factory, obj.init, obj.kw_only):
                self.feed(value if value is not dataclasses.MISSING else "<missing>")
            return
        self.feed(cls)
        if dataclasses.is_dataclass(obj):
            for field in dataclasses.fields(obj):
                self.put("field", field.name)
                self.feed(getattr(obj, field.name))
            return
        state = getattr(obj, "__dict__", None)
        if isinstance(state, dict) and _origin(module) == "user":
            self.feed(state)
            return
        try:
            self.put("pickle", pickle.dumps(obj, protocol=4))
        except Exception:                        # no stable form: never reuse across processes
            self.opaque.append(f"{module}.{cls.__qualname__}")
            self.put("opaque", _PROCESS_TOKEN)


def _code_names(code: types.CodeType) -> frozenset[str]:
    """Global and attribute names used by ``code`` and the code nested in it."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _code_names(const)
    return frozenset(names)


def fingerprint(obj: object) -> str:
    """A hex digest of ``obj`` that changes whenever anything its code can reach changes.

    Functions are hashed by bytecode, constants, defaults and closure values, plus the value
    of every global name they use, recursing into the user's own functions, classes and
    modules (for a module, the attributes the code uses).  rheoframe's own objects are
    hashed by name (their source is in the environment digest), installed libraries' by
    name and version.  A value with no stable form (no pickle) gets a per-process digest,
    with a warning: correct, but not reused across processes.

    Parameters
    ----------
    obj : object
        Any value: a function, class, module, container, array, ...

    Returns
    -------
    str
        A SHA-256 hex digest.
    """
    fp = _Fingerprint()
    fp.feed(obj)
    if fp.opaque:
        warnings.warn(f"rheoframe cache: cannot fingerprint {sorted(set(fp.opaque))}; the "
                      f"code generated for {obj!r} will not be reused by other processes",
                      stacklevel=2)
    return fp.h.hexdigest()


def key(model_cls: type, *parts: object) -> str:
    """The cache key of the code generated for ``model_cls`` and the caller's ``parts``.

    Parameters
    ----------
    model_cls : type
        The model class (fingerprinted with everything its code reaches).
    *parts : object
        What else the generated code depends on: flow pattern, clock, pruned components,
        waveform (plain values).

    Returns
    -------
    str
        24 hex digits of a SHA-256 over :func:`environment_digest`, the class and ``parts``.
    """
    fp = _Fingerprint()
    fp.put(environment_digest(), f"{model_cls.__module__}.{model_cls.__qualname__}")
    fp.feed(model_cls)
    fp.feed(parts)
    if fp.opaque:
        warnings.warn(f"rheoframe cache: cannot fingerprint {sorted(set(fp.opaque))} reached "
                      f"from {model_cls.__qualname__}; its code will be regenerated in every "
                      f"process", stacklevel=2)
    return fp.h.hexdigest()[:24]


# --- entries ------------------------------------------------------------------------------


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically.

    The text goes to a temporary file beside ``path``, is flushed to disk and renamed into
    place: concurrent readers see all of it or nothing, and a crash leaves no partial file
    under ``path``.

    Parameters
    ----------
    path : Path
        Destination; its directory must exist.
    text : str
        Content, written as UTF-8.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f"{ENTRY_PREFIX}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive advisory lock on ``path`` (created if needed; no-op without fcntl)."""
    try:
        import fcntl
    except ImportError:                           # pragma: no cover (Windows)
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _import(path: Path, name: str, key: str) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
        if getattr(module, "CACHE_KEY", None) != key:
            raise ImportError(f"{path} does not end with its key (truncated or foreign)")
    except BaseException:
        del sys.modules[name]
        raise
    return module


def cached_module(prefix: str, key: str, generate: Callable[[], str]) -> types.ModuleType:
    """The module ``<prefix>_<key>`` from the cache, generated on a miss.

    Safe when several processes ask at once: one generates, the others wait for it.  A
    damaged entry (truncated, unreadable, not ending with its key) is regenerated.  A new
    entry triggers :func:`evict`.

    Parameters
    ----------
    prefix : str
        Start of the entry's name, ``rf_<something>`` (the files the cache owns start with
        ``rf_``).
    key : str
        The entry's :func:`key`.
    generate : callable
        ``generate() -> str``: the module's source, called only on a miss.

    Returns
    -------
    module
        The imported module (kept in ``sys.modules`` for the process).
    """
    stem = f"{prefix}_{key}"
    name = f"rheoframe_generated_{stem}"
    if name in sys.modules:
        return sys.modules[name]
    directory = cache_dir()
    path, lock = directory / f"{stem}.py", directory / f"{stem}.lock"
    for attempt in range(2):
        if not path.exists():
            with _locked(lock):
                if not path.exists():
                    write_atomic(path, generate() + f"\nCACHE_KEY = {key!r}\n")
                    evict(keep={stem})
        try:
            module = _import(path, name, key)
        except Exception:                         # damaged, foreign or evicted meanwhile
            if attempt:
                raise
            with _locked(lock):
                with contextlib.suppress(FileNotFoundError):
                    if path.exists() and not _valid(path, key):
                        path.unlink()
            continue
        with contextlib.suppress(OSError):
            os.utime(lock)                        # last use, for LRU eviction
        return module
    raise AssertionError("unreachable")


def _valid(path: Path, key: str) -> bool:
    try:
        return path.read_text(encoding="utf-8").endswith(f"\nCACHE_KEY = {key!r}\n")
    except (OSError, UnicodeDecodeError):
        return False


@dataclasses.dataclass(frozen=True)
class CacheEntry:
    """One cache entry: its generated module and the files cached beside it.

    Attributes
    ----------
    stem : str
        ``<prefix>_<key>``.
    files : tuple of Path
        Every file of the entry.
    size : int
        Their total size, bytes.
    last_used : float
        When it was last loaded (seconds since the epoch).
    """

    stem: str
    files: tuple[Path, ...]
    size: int
    last_used: float


def _owned_files(directory: Path) -> Iterator[Path]:
    for folder in (directory, directory / "__pycache__"):
        if folder.is_dir():
            yield from (p for p in folder.iterdir()
                        if p.name.startswith(ENTRY_PREFIX) and p.is_file())


def entries(directory: Path | None = None) -> list[CacheEntry]:
    """The cache's entries, least recently used first.

    Parameters
    ----------
    directory : Path, optional
        The cache directory (default: :func:`cache_dir`).

    Returns
    -------
    list of CacheEntry
        One per entry: its stem, files, size and last use.
    """
    directory = cache_dir() if directory is None else directory
    groups: dict[str, list[tuple[Path, os.stat_result]]] = {}
    for p in _owned_files(directory):
        if p.name.endswith(".tmp"):
            continue
        with contextlib.suppress(FileNotFoundError):
            groups.setdefault(p.name.split(".")[0], []).append((p, p.stat()))
    out = [CacheEntry(stem, tuple(p for p, _ in files), sum(s.st_size for _, s in files),
                      max(s.st_mtime for _, s in files))
           for stem, files in groups.items()]
    return sorted(out, key=lambda e: (e.last_used, e.stem))


def _remove(files: tuple[Path, ...]) -> None:
    for p in files:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()


def evict(limit: int | None = None, keep: set[str] | frozenset[str] = frozenset(),
          directory: Path | None = None) -> int:
    """Remove least recently used entries until the cache holds at most ``limit`` bytes.

    Also removes temporary files left by writers that died (older than an hour).

    Parameters
    ----------
    limit : int, optional
        Size bound in bytes (default: :func:`max_bytes`).
    keep : set of str
        Stems of entries never to remove (the one just written).
    directory : Path, optional
        The cache directory (default: :func:`cache_dir`).

    Returns
    -------
    int
        The number of entries removed.
    """
    directory = cache_dir() if directory is None else directory
    limit = max_bytes() if limit is None else limit
    now = time.time()
    for p in _owned_files(directory):
        with contextlib.suppress(FileNotFoundError):
            if p.name.endswith(".tmp") and now - p.stat().st_mtime > _STALE_TMP_S:
                p.unlink()
    found = entries(directory)
    total = sum(e.size for e in found)
    removed = 0
    for entry in found:
        if total <= limit:
            break
        if entry.stem in keep:
            continue
        _remove(entry.files)
        total -= entry.size
        removed += 1
    return removed


def clear(directory: Path | None = None) -> tuple[int, int]:
    """Remove every entry: only files the cache owns (names starting with ``rf_``).

    Parameters
    ----------
    directory : Path, optional
        The cache directory (default: :func:`cache_dir`).

    Returns
    -------
    tuple of int
        ``(entries removed, bytes freed)``.
    """
    directory = cache_dir() if directory is None else directory
    found = entries(directory)
    for entry in found:
        _remove(entry.files)
    for p in _owned_files(directory):                # temporary files
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return len(found), sum(e.size for e in found)


def describe(directory: Path | None = None) -> dict[str, Any]:
    """Summary of the cache.

    Parameters
    ----------
    directory : Path, optional
        The cache directory (default: :func:`cache_dir`).

    Returns
    -------
    dict
        ``directory`` (str), ``entries`` (int), ``bytes`` (int, total size) and
        ``max_bytes`` (int, the bound).
    """
    directory = cache_dir() if directory is None else directory
    found = entries(directory)
    return {"directory": str(directory), "entries": len(found),
            "bytes": sum(e.size for e in found), "max_bytes": max_bytes()}
