"""A data set to fit: a protocol, its x column, observed columns with standard errors.

The protocol settings the data determine (strain or time grid, rates, frequencies,
amplitudes) come from the x column; ``settings`` holds the rest.  Parameters held fixed for
this data set only (e.g. the target shape index ``p0`` of one curve) go in ``fixed``.
Every array is checked when the data set is made: a ``ValueError`` names the data's source
and column for NaN or infinite values, non-positive errors, unsorted or duplicate x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rheoframe.fit.grid import ProtocolGrid, fittable_class

__all__ = ["Dataset"]


def _check_finite(values: np.ndarray, source: str, column: str) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if values.ndim != 1:
        raise ValueError(f"{source}: column {column!r} must be 1-D")
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(f"{source}: column {column!r} has {bad.size} NaN or infinite "
                         f"value(s), first at row {bad[0]}")
    return values


@dataclass
class Dataset:
    """Observed columns of one protocol run, with optional standard errors.

    Parameters
    ----------
    protocol : str
        Protocol name, e.g. ``"Startup"``, ``"FlowCurve"``, ``"FrequencySweep"``.
    x_name : str
        The independent variable: ``strain``, ``time``, ``rate``, ``frequency`` or
        ``amplitude`` (which ones a protocol accepts: its ``axes``,
        :data:`~rheoframe.fit.grid.X_COLUMNS`).
    x : ndarray, shape (n,)
        Strictly increasing x values.
    observed : dict of str to ndarray, each shape (n,)
        Observed columns, named like result fields (``shear_stress``, ``perimeter``,
        ``orientation_xy``, ``first_normal_stress_difference``, ``storage_modulus``, ...).
    errors : dict of str to ndarray, optional
        Standard errors (``> 0``, same units as the column) of some or all columns; used as
        weights ``1 / error``.  ``None`` or ``{}``: no errors.
    settings : dict, optional
        Protocol settings not given by the data (e.g. ``{"rate": 1e-3}`` for a startup);
        ``None`` for none.
    fixed : dict, optional
        Model parameters fixed for this data set only (e.g. ``{"p0": 3.6}``); ``None`` for
        none.
    source : str
        Where the data came from (a file name); quoted in every error message.
    label : str, optional
        Short name for figures and output files (default: derived from the source).
    explicit_columns : bool
        The observed columns were chosen by the user (a column the model does not output
        is then an error); if False (all columns of a file) such columns are dropped with
        a warning.
    """

    protocol: str
    x_name: str
    x: np.ndarray
    observed: dict[str, np.ndarray]
    errors: dict[str, np.ndarray] = field(default_factory=dict)   # None accepted: {}
    settings: dict = field(default_factory=dict)                   # None accepted: {}
    fixed: dict[str, float] = field(default_factory=dict)          # None accepted: {}
    source: str = "data"
    label: str | None = None
    explicit_columns: bool = True

    def __post_init__(self) -> None:
        try:
            allowed = fittable_class(self.protocol).axes
        except ValueError as exc:
            raise ValueError(f"{self.source}: {exc}") from None
        if self.x_name not in allowed:
            raise ValueError(f"{self.source}: {self.protocol} data need an x column from "
                             f"{allowed}, got {self.x_name!r}")
        x = _check_finite(self.x, self.source, self.x_name)
        if x.size < 2:
            raise ValueError(f"{self.source}: column {self.x_name!r} needs at least 2 rows")
        step = np.diff(x)
        if np.any(step == 0):
            i = int(np.flatnonzero(step == 0)[0])
            raise ValueError(f"{self.source}: column {self.x_name!r} has duplicate value "
                             f"{x[i]:g} (rows {i} and {i + 1})")
        if np.any(step < 0):
            i = int(np.flatnonzero(step < 0)[0])
            raise ValueError(f"{self.source}: column {self.x_name!r} is not sorted "
                             f"(row {i + 1}: {x[i + 1]:g} after {x[i]:g}); sort it "
                             f"increasing")
        self.x = x
        if not self.observed:
            raise ValueError(f"{self.source}: no observed columns to fit")
        observed = {}
        for name, values in self.observed.items():
            values = _check_finite(values, self.source, name)
            if values.shape != x.shape:
                raise ValueError(f"{self.source}: column {name!r} has {values.size} rows, "
                                 f"{self.x_name!r} has {x.size}")
            observed[name] = values
        self.observed = observed
        errors = {}
        for name, values in (self.errors or {}).items():
            if name not in observed:
                raise ValueError(f"{self.source}: column {name + '_error'!r} has no "
                                 f"observed column {name!r}")
            values = _check_finite(values, self.source, name + "_error")
            if values.shape != x.shape:
                raise ValueError(f"{self.source}: column {name + '_error'!r} has "
                                 f"{values.size} rows, {self.x_name!r} has {x.size}")
            bad = np.flatnonzero(values <= 0)
            if bad.size:
                raise ValueError(f"{self.source}: column {name + '_error'!r} must be > 0; "
                                 f"row {bad[0]} is {values[bad[0]]:g}")
            errors[name] = values
        self.errors = errors
        self.settings = dict(self.settings or {})
        self.fixed = {k: float(v) for k, v in (self.fixed or {}).items()}
        if self.label is None:
            name = self.source.replace("\\", "/").rsplit("/", 1)[-1]
            stem, dot, suffix = name.rpartition(".")
            known = ("csv", "tsv", "tab", "txt", "xlsx", "xlsm", "xls")
            self.label = (stem if dot and suffix.lower() in known else name) or self.protocol

    @property
    def n_points(self) -> int:
        """Number of observed values (rows times columns)."""
        return self.x.size * len(self.observed)

    @property
    def weighted(self) -> bool:
        """Whether every observed column carries standard errors."""
        return set(self.errors) == set(self.observed)

    def grid(self, x: np.ndarray | None = None) -> ProtocolGrid:
        """The protocol on the data's x values (or on other increasing ``x``)."""
        return ProtocolGrid(self.protocol, self.settings, self.x_name,
                            self.x if x is None else np.asarray(x, dtype=float))

    def describe(self) -> dict:
        """Plain-JSON summary: protocol, settings, fixed parameters, columns, source."""
        settings = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                    for k, v in self.settings.items()}
        return {"label": self.label, "source": self.source, "protocol": self.protocol,
                "settings": settings, "fixed": dict(self.fixed), "x": self.x_name,
                "columns": list(self.observed), "errors": sorted(self.errors),
                "rows": int(self.x.size)}
