"""One rule for every user-given number: real and finite, bools and strings refused.

Protocols, model parameters and solvers all check their inputs here, so a bad value gets the
same kind of error everywhere: ``TypeError`` for a value of the wrong type (a string, a bool,
``None`` where a number is needed), ``ValueError`` for a number outside its allowed range
(NaN and inf included), each naming the parameter and the range.

User-given directories (output folders, stores, the cache) are checked by
:func:`writable_directory`: one line naming the path and the problem, before any work.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Real", "Integer", "Choice", "RealArray", "Flag", "real", "interval",
           "writable_directory"]


def interval(name: str, lower: float, upper: float, closed: str = "") -> str:
    """The allowed range as text, e.g. ``"0 < rate < inf"``."""
    lo = "<=" if closed in ("lower", "both") else "<"
    hi = "<=" if closed in ("upper", "both") else "<"
    return f"{lower:g} {lo} {name} {hi} {upper:g}"


def _is_real(value) -> bool:
    if type(value) is float or type(value) is int:
        return True
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def real(name: str, value, lower: float = -math.inf, upper: float = math.inf,
         closed: str = "", allow_inf: bool = False) -> float:
    """``value`` as a float if it is a real number inside the range.

    Parameters
    ----------
    name : str
        The parameter, for the message.
    value
        What the user gave.
    lower, upper : float
        Allowed range; open at the ends unless ``closed`` (``"lower"``, ``"upper"``,
        ``"both"``) says otherwise.
    allow_inf : bool
        Whether ``+inf`` is accepted (where it means "forever" or "steady").

    Raises
    ------
    TypeError
        If ``value`` is not a real number (strings, bools, ``None``, complex...).
    ValueError
        If it is NaN, infinite (unless allowed) or outside ``[lower, upper]``.
    """
    if not _is_real(value):
        raise TypeError(f"{name} must be a real number ({interval(name, lower, upper, closed)})"
                        f", got {value!r} of type {type(value).__name__}")
    x = float(value)
    lo_ok = x >= lower if closed in ("lower", "both") else x > lower
    hi_ok = x <= upper if closed in ("upper", "both") else x < upper
    finite = math.isfinite(x) or (allow_inf and x == math.inf)
    if not (finite and lo_ok and (hi_ok or (allow_inf and x == math.inf))):
        extra = " or inf" if allow_inf else ""
        raise ValueError(f"{name} = {value!r} is outside the allowed range "
                         f"{interval(name, lower, upper, closed)}{extra}")
    return x


@dataclass(frozen=True)
class Real:
    """A real, finite number in a range (see :func:`real`); ``optional`` accepts ``None``."""

    lower: float = -math.inf
    upper: float = math.inf
    closed: str = ""
    optional: bool = False
    allow_inf: bool = False

    def __call__(self, name: str, value):
        """Return ``value`` checked; ``TypeError``/``ValueError`` name ``name`` and the range."""
        if value is None and self.optional:
            return None
        return real(name, value, self.lower, self.upper, self.closed, self.allow_inf)

    def describe(self, name: str) -> str:
        """The allowed values in words, for error messages."""
        text = interval(name, self.lower, self.upper, self.closed)
        return text + (" or None" if self.optional else "")


@dataclass(frozen=True)
class Integer:
    """An integer ``>= minimum`` (integral floats such as ``201.0`` are accepted)."""

    minimum: int = 0
    maximum: int | None = None

    def __call__(self, name: str, value) -> int:
        """Return ``value`` as an int; ``TypeError``/``ValueError`` name ``name``."""
        if not _is_real(value):
            raise TypeError(f"{name} must be an integer >= {self.minimum}, got {value!r} of "
                            f"type {type(value).__name__}")
        if not (math.isfinite(float(value)) and float(value).is_integer()):
            raise ValueError(f"{name} = {value!r} must be an integer >= {self.minimum}")
        n = int(value)
        if n < self.minimum or (self.maximum is not None and n > self.maximum):
            top = "" if self.maximum is None else f" and <= {self.maximum}"
            raise ValueError(f"{name} = {value!r} must be an integer >= {self.minimum}{top}")
        return n

    def describe(self, name: str) -> str:
        """The allowed values in words, for error messages."""
        return f"integer {name} >= {self.minimum}"


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of strings."""

    options: tuple[str, ...]

    def __call__(self, name: str, value) -> str:
        """Return ``value`` if it is one of the options; else ``TypeError``/``ValueError``."""
        if not isinstance(value, str):
            raise TypeError(f"{name} must be one of {self.options}, got {value!r}")
        if value not in self.options:
            raise ValueError(f"{name} must be one of {self.options}, got {value!r}")
        return value

    def describe(self, name: str) -> str:
        """The allowed values in words, for error messages."""
        return f"{name} in {self.options}"


@dataclass(frozen=True)
class Flag:
    """A bool (``True``/``False`` only)."""

    def __call__(self, name: str, value) -> bool:
        """Return ``value`` as a bool; ``TypeError`` unless ``True`` or ``False``."""
        if not isinstance(value, bool | np.bool_):
            raise TypeError(f"{name} must be True or False, got {value!r}")
        return bool(value)

    def describe(self, name: str) -> str:
        """The allowed values in words, for error messages."""
        return f"{name} True or False"


@dataclass(frozen=True)
class RealArray:
    """A non-empty 1-D array of real numbers, each in a range (a read-only float copy)."""

    lower: float = -math.inf
    upper: float = math.inf
    closed: str = ""

    def __call__(self, name: str, value) -> np.ndarray:
        """Return ``value`` as a non-empty 1-D float array, every entry checked."""
        if (isinstance(value, np.ndarray) and value.ndim == 1 and value.size
                and value.dtype.kind in "iuf"):
            out = value.astype(float)          # the common case, checked at once
            lo = out >= self.lower if self.closed in ("lower", "both") else out > self.lower
            hi = out <= self.upper if self.closed in ("upper", "both") else out < self.upper
            if np.all(np.isfinite(out) & lo & hi):
                out.setflags(write=False)
                return out
        if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
            if _is_real(value):
                value = [value]
            else:
                raise TypeError(f"{name} must be a 1-D sequence of real numbers, got "
                                f"{value!r}")
        items = list(np.asarray(value, dtype=object).ravel()) if np.ndim(value) else []
        if np.ndim(value) != 1 or not items:
            raise ValueError(f"{name} must be a non-empty 1-D sequence of numbers "
                             f"({interval(name + '[i]', self.lower, self.upper, self.closed)}),"
                             f" got {value!r}")
        out = np.array([real(f"{name}[{i}]", x, self.lower, self.upper, self.closed)
                        for i, x in enumerate(items)])
        out.setflags(write=False)
        return out

    def describe(self, name: str) -> str:
        """The allowed values in words, for error messages."""
        return "non-empty 1-D: " + interval(name + "[i]", self.lower, self.upper, self.closed)


def _file_above(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` if it is not a directory, else None."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def writable_directory(path: str | os.PathLike, label: str, *, create: bool = True,
                       writable: bool = True) -> Path:
    """``path`` as a directory that exists (created if ``create``) and can be written into.

    Parameters
    ----------
    path : str or path-like
        The directory.
    label : str
        What the user gave, for the message: ``"--out o16"``, ``"RHEOFRAME_CACHE_DIR=/x"``.
    create : bool
        Create it (and its parents) when missing.
    writable : bool
        Check that a file can be created in it (one is created and removed).

    Returns
    -------
    Path

    Raises
    ------
    NotADirectoryError
        If ``path`` (or the nearest existing folder above it) is a file:
        ``"--out o16 is a file, not a directory"``.
    FileNotFoundError
        If it is missing and ``create`` is false.
    OSError
        If it cannot be created or written (the message names ``label`` and the reason).
    """
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(f"{label} is a file, not a directory")
    if not path.exists():
        blocker = _file_above(path)
        if blocker is not None:
            raise NotADirectoryError(f"{label} cannot be created: {blocker} is a file, not a "
                                     f"directory")
        if not create:
            raise FileNotFoundError(f"{label} does not exist")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise type(exc)(f"{label} cannot be created: {exc.strerror or exc}") from None
    if writable:
        probe = path / f".rheoframe-write-test-{os.urandom(8).hex()}"
        try:
            probe.touch()
            probe.unlink()
        except OSError as exc:
            raise type(exc)(f"{label} is not writable: {exc.strerror or exc}") from None
    return path
