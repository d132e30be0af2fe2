"""Cache keys: a digest of everything that can change the generated code, and of nothing
else.

The key (:func:`key`) is a SHA-256 over

- rheoframe's version, the Python, numpy, sympy, numba and llvmlite versions;
- the code generator: the source of :data:`GENERATOR` (code generation, the derivation, the
  solver template that is copied into every generated module, the numba signatures) and of
  every rheoframe module they import, at any depth and anywhere in the file
  (:func:`source_modules`);
- the model class, fingerprinted recursively (:func:`fingerprint`): its methods' code,
  defaults and closure values, and every global they reach, recursing into the user's own
  helper functions, classes and modules (a script, a notebook's ``__main__``), so editing a
  module-level constant that a helper uses gives a new key.  rheoframe's own objects that
  it reaches (its base class, ``rheoframe.constitutive.tensor`` helpers, a built-in model's
  module) are hashed by the source of their module and of every rheoframe module that imports;
- what the caller adds (the flow pattern, clock, pruned components, waveform); a module that
  prints code of its own and that no model reaches (the sensitivity system) adds its own
  source (:func:`module_digest`).  The instantaneous-step limit needs none: every model's
  base class reaches :mod:`rheoframe.solving.step` through its drivers.

So an edit to the tissue model's module, to a helper it calls or to the generator gives a
new key, while an edit to a module that no generated code depends on (``rheoframe.fit``,
the protocols, the sweep engine, this cache package) does not.  Source files are read once
per process: an edit to a *file* is seen by the next process.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import functools
import hashlib
import importlib.util
import os
import pickle
import sys
import sysconfig
import types
import warnings
from collections.abc import Mapping
from importlib.machinery import ModuleSpec
from pathlib import Path

from rheoframe._version import __version__

__all__ = ["environment_digest", "fingerprint", "key", "keyed", "Bindings", "source_digest",
           "source_modules", "module_digest", "GENERATOR", "LIBRARIES"]

#: The modules that write the generated code: their source, and that of every rheoframe
#: module they import, enters every key.
GENERATOR = ("rheoframe.constitutive.codegen", "rheoframe.constitutive.derive",
             "rheoframe.solvers.rosenbrock", "rheoframe.solvers.radau",
             "rheoframe.solvers.signatures")
#: Never part of a source closure: the cache names and stores entries, and what they contain
#: does not depend on it.
_NOT_SOURCE = "rheoframe.cache"
LIBRARIES = ("numpy", "sympy", "numba", "llvmlite")
_PROCESS_TOKEN = os.urandom(16).hex()  # for values that cannot be fingerprinted
_MISSING = object()                    # an unbound name, in :class:`Bindings`


def _is_source(name: str) -> bool:
    return name.split(".")[0] == "rheoframe" and not (
        name == _NOT_SOURCE or name.startswith(_NOT_SOURCE + "."))


@functools.cache
def _spec(name: str) -> ModuleSpec | None:
    try:
        return importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None


def _is_package(name: str) -> bool:
    spec = _spec(name)
    return spec is not None and spec.submodule_search_locations is not None


def _source_file(name: str) -> Path | None:
    spec = _spec(name)
    origin = getattr(spec, "origin", None)
    return Path(origin) if origin and origin.endswith(".py") else None


@functools.cache
def _read_source(path: Path) -> bytes:
    return path.read_bytes()


@functools.cache
def _imports(name: str) -> frozenset[str]:
    """The rheoframe modules that module ``name`` imports (any statement in its file)."""
    path = _source_file(name)
    if path is None:
        return frozenset()
    package = name if _is_package(name) else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(_read_source(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = importlib.util.resolve_name("." * node.level + (node.module or ""),
                                               package) if node.level else node.module
            if base is None or not _is_source(base):
                continue
            submodules = {f"{base}.{a.name}" for a in node.names
                          if _is_package(base) and _spec(f"{base}.{a.name}") is not None}
            found.update(submodules)
            if len(submodules) < len(node.names):       # names defined in ``base`` itself
                found.add(base)
    return frozenset(m for m in found if _is_source(m))


@functools.cache
def source_modules(*roots: str) -> tuple[str, ...]:
    """The rheoframe modules ``roots`` consist of: themselves and every rheoframe module
    they import, transitively (except the cache package).

    Parameters
    ----------
    *roots : str
        Module names, e.g. ``"rheoframe.models.tissue"``.

    Returns
    -------
    tuple of str
        Sorted module names.
    """
    seen: set[str] = set()
    todo = [r for r in roots if _is_source(r)]
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(_imports(name))
    return tuple(sorted(seen))


@functools.cache
def source_digest(*roots: str) -> str:
    """Digest of the source files of :func:`source_modules` ``(*roots)`` (read once per
    process).

    Parameters
    ----------
    *roots : str
        Module names.

    Returns
    -------
    str
        A SHA-256 hex digest over each module's name and file.
    """
    h = hashlib.sha256()
    for name in source_modules(*roots):
        path = _source_file(name)
        h.update(f"{name}\n".encode())
        h.update(b"" if path is None else _read_source(path))
    return h.hexdigest()


@functools.cache
def module_digest(name: str) -> str:
    """Digest of module ``name``'s own source file (read once per process), for a code
    generator outside :data:`GENERATOR` to put in its keys.

    A module that prints code of its own and that no model's source closure reaches (the
    sensitivity system) adds this to the ``parts`` of its :func:`key`, so an edit to it gives
    its entries new keys without touching those of every model; what it calls to generate
    (the derivation, the code printer) is in :data:`GENERATOR` already.

    Parameters
    ----------
    name : str
        A module name (``__name__`` of the caller).

    Returns
    -------
    str
        A SHA-256 hex digest over the module's name and file.
    """
    path = _source_file(name)
    h = hashlib.sha256(f"{name}\n".encode())
    h.update(b"" if path is None else _read_source(path))
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def environment_digest() -> str:
    """Digest of rheoframe's version, the library versions and the source of the code
    generator (:data:`GENERATOR` and what it imports), once per process.
    """
    h = hashlib.sha256()
    h.update(f"rheoframe {__version__}\n{sys.implementation.name} {sys.version}\n".encode())
    for name in LIBRARIES:
        h.update(f"{name} {_library_version(name)}\n".encode())
    h.update(source_digest(*GENERATOR).encode())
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
    """``"framework"`` (rheoframe, hashed by source, :func:`source_digest`), ``"library"``
    (an installed package or the standard library, hashed by version) or ``"user"``
    (hashed by value).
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
        self.names: list[tuple[Mapping[str, object], str, object]] = []
        self.cells: list[tuple[types.CellType, object]] = []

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
        if origin == "framework":
            self.put(source_digest(module))
            return
        self._code(fn.__code__)
        self.feed(fn.__defaults__)
        self.feed(fn.__kwdefaults__)
        for name, cell in zip(fn.__code__.co_freevars, fn.__closure__ or (), strict=True):
            self.put("closure", name)
            try:
                value = cell.cell_contents
            except ValueError:                    # an empty cell
                self.cells.append((cell, _MISSING))
                self.put("empty cell")
                continue
            self.cells.append((cell, value))
            self.feed(value)
        names = _code_names(fn.__code__)
        for name in sorted(names):
            if name in fn.__globals__:
                self.put("global", name)
                self.names.append((fn.__globals__, name, fn.__globals__[name]))
                self.feed(fn.__globals__[name], names)

    def _module(self, module: types.ModuleType, names: frozenset[str]) -> None:
        origin = _origin(module.__name__)
        self.put("module", module.__name__, origin)
        if origin == "library":
            self.put(_library_version(module.__name__.split(".")[0]))
        elif origin == "framework":
            self.put(source_digest(module.__name__))
        else:                                    # the attributes the referring code uses
            namespace = vars(module)
            for name in sorted(names):
                if name in namespace:
                    self.put("attribute", name)
                    self.names.append((namespace, name, namespace[name]))
                    self.feed(namespace[name], names)

    def _class(self, cls: type) -> None:
        origin = _origin(cls.__module__)
        self.put("class", cls.__module__, cls.__qualname__, origin)
        if origin == "library":
            self.put(_library_version(cls.__module__.split(".")[0]))
            return
        if origin == "framework":
            self.put(source_digest(cls.__module__))
            return
        for base in cls.__mro__[1:]:
            self.feed(base)
        members = vars(cls)
        for name, value in members.items():
            if name not in _CLASS_SKIP:
                self.put("member", name)
                self.names.append((members, name, value))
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
    hashed by the source of their module and what it imports (:func:`source_digest`),
    installed libraries' by name and version.  A value with no stable form (no pickle) gets
    a per-process digest, with a warning: correct, but not reused across processes.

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


@dataclasses.dataclass(frozen=True, eq=False)
class Bindings:
    """The name bindings a fingerprint followed, to tell cheaply whether it still holds.

    A fingerprint reads values through names: a function's globals, a module's attributes,
    a class's members, closure cells.  :meth:`unchanged` checks that each name still refers
    to the very object that was hashed (a few dictionary look-ups, no hashing), so a helper
    or constant that is *rebound* (a notebook cell or script run again, a module reloaded,
    ``module.GAIN = 3``) is noticed.  A value changed *in place* (an array's entries, a
    dict's items, an object's attributes) is not: the next process sees it.

    Attributes
    ----------
    names : tuple of (mapping, str, object)
        Namespace, name and the object the name referred to.
    cells : tuple of (cell, object)
        Closure cells and their contents (a sentinel for an empty cell).
    """

    names: tuple[tuple[Mapping[str, object], str, object], ...] = ()
    cells: tuple[tuple[types.CellType, object], ...] = ()

    def unchanged(self) -> bool:
        """``True`` while every name still refers to the object that was hashed."""
        for namespace, name, value in self.names:
            if namespace.get(name, _MISSING) is not value:
                return False
        for cell, value in self.cells:
            try:
                current = cell.cell_contents
            except ValueError:
                current = _MISSING
            if current is not value:
                return False
        return True


def keyed(model_cls: type, *parts: object) -> tuple[str, Bindings]:
    """:func:`key`, with the :class:`Bindings` that tell whether it still holds.

    Parameters
    ----------
    model_cls : type
        The model class (fingerprinted with everything its code reaches).
    *parts : object
        What else the generated code depends on (plain values).

    Returns
    -------
    key : str
        As :func:`key`.
    bindings : Bindings
        The names the fingerprint read values through.
    """
    return _keyed(model_cls, parts, stacklevel=3)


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
    return _keyed(model_cls, parts, stacklevel=3)[0]


def _keyed(model_cls: type, parts: tuple, stacklevel: int) -> tuple[str, Bindings]:
    fp = _Fingerprint()
    fp.put(environment_digest(), f"{model_cls.__module__}.{model_cls.__qualname__}")
    fp.feed(model_cls)
    fp.feed(parts)
    if fp.opaque:
        warnings.warn(f"rheoframe cache: cannot fingerprint {sorted(set(fp.opaque))} reached "
                      f"from {model_cls.__qualname__}; its code will be regenerated in every "
                      f"process", stacklevel=stacklevel + 1)
    return fp.h.hexdigest()[:24], Bindings(tuple(fp.names), tuple(fp.cells))
