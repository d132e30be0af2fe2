"""Data in: CSV/TSV and Excel files, pandas DataFrames, results and sweep stores.

Columns are named like result fields (``shear_stress``, ``perimeter``, ``orientation_xy``,
``storage_modulus``, ...), with ``<name>_error`` holding standard errors (or, for data with
relative noise and no error columns, ``relative_error``: errors proportional to the
values).  The x column is ``strain``, ``time``, ``rate``, ``frequency`` or ``amplitude``;
a creep's ``strain`` and ``rate`` are observables, not axes.
"""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from rheoframe.fit.columns import result_columns
from rheoframe.fit.dataset import Dataset
from rheoframe.fit.grid import axis_columns, fittable_class, x_columns

__all__ = ["read_table", "from_frame", "load_dataset", "from_result", "from_store",
           "relative_errors"]

_SEPARATORS = {".csv": ",", ".tsv": "\t", ".tab": "\t", ".txt": None}
_EXCEL = (".xlsx", ".xlsm", ".xls")
#: Settings of a protocol's ``to_dict()`` that the x column determines.
_FROM_X = {"name", "strain", "n", "rates", "frequencies", "amplitudes", "duration",
           "threshold", "stop_at_threshold", "spacing", "decades", "points_per_cycle"}


def read_table(path: str | Path, sheet: str | int | None = None):
    """Read a data file into a :class:`pandas.DataFrame`.

    Parameters
    ----------
    path : str or Path
        ``.csv`` (comma), ``.tsv``/``.tab`` (tab), ``.txt`` (whitespace) or Excel
        (``.xlsx``/``.xlsm``/``.xls``; needs the ``excel`` extra, openpyxl).
    sheet : str or int, optional
        Excel sheet (default: the first).
    """
    import pandas as pd

    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise FileNotFoundError(f"data file {str(path)!r} does not exist")
    if path.stat().st_size == 0:
        raise ValueError(f"data file {str(path)!r} is empty: expected a header row of column "
                         f"names and data rows")
    if suffix in _EXCEL:
        try:
            return pd.read_excel(path, sheet_name=0 if sheet is None else sheet)
        except (ValueError, OSError, KeyError) as exc:   # not a workbook, a missing sheet
            if _is_text(path):
                raise ValueError(f"data file {str(path)!r} is named {suffix} but holds text "
                                 f"(a CSV?): rename it to .csv, .tsv or .txt") from None
            raise ValueError(f"data file {str(path)!r} is not a readable Excel workbook "
                             f"({exc})") from None
    if suffix not in _SEPARATORS:
        raise ValueError(f"{path}: unknown data format {suffix!r}; use .csv, .tsv, .tab, "
                         f".txt or {', '.join(_EXCEL)}")
    sep = _SEPARATORS[suffix]
    try:
        if sep is None:
            frame = pd.read_csv(path, sep=r"\s+", comment="#")
        else:
            frame = pd.read_csv(path, sep=sep, comment="#", skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise ValueError(f"data file {str(path)!r} has no columns (only blank or comment "
                         f"lines)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ValueError(f"data file {str(path)!r} is not a readable {suffix} table "
                         f"({str(exc).splitlines()[0]})") from None
    if frame.empty:
        raise ValueError(f"data file {str(path)!r} has a header ({', '.join(map(str, frame))}) "
                         f"but no data rows")
    return frame


def _is_text(path: Path) -> bool:
    """Whether the file's first kilobyte decodes as UTF-8 text without NUL bytes."""
    head = path.read_bytes()[:1024]
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\0" not in head


def _numeric(frame, name: str, source: str) -> np.ndarray:
    import pandas as pd

    values = pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float)
    raw = frame[name].to_numpy()
    bad = np.flatnonzero(np.isnan(values) & pd.notna(raw))
    if bad.size:
        raise ValueError(f"{source}: column {name!r} has a non-numeric value "
                         f"{raw[bad[0]]!r} at row {bad[0]}")
    return values


def relative_errors(observed: Mapping[str, np.ndarray], level: float,
                    source: str = "data") -> dict[str, np.ndarray]:
    """Standard errors ``level * |value|`` for every column of ``observed``.

    Parameters
    ----------
    observed : dict of str to ndarray
        The fitted columns.
    level : float
        Relative error, ``0 < level < 1`` (``0.02`` for 2 % noise).
    source : str
        Quoted in error messages.

    Raises
    ------
    ValueError
        If ``level`` is out of range, or a column has a value 0 (whose relative error would
        be 0); the message names the column and the row.
    """
    if isinstance(level, bool) or not isinstance(level, numbers.Real) or not 0 < level < 1:
        raise ValueError(f"{source}: relative_error = {level!r} must be a number with "
                         f"0 < relative_error < 1 (e.g. 0.02 for 2 % noise)")
    errors = {}
    for name, values in observed.items():
        values = np.asarray(values, dtype=float)
        zero = np.flatnonzero(values == 0)
        if zero.size:
            raise ValueError(f"{source}: relative_error cannot weight column {name!r}: it is "
                             f"0 at row {zero[0]}; give a {name + '_error'!r} column instead")
        errors[name] = float(level) * np.abs(values)
    return errors


def from_frame(frame, protocol: str, *, settings: Mapping | None = None,
               fixed: Mapping | None = None, columns: Iterable[str] | None = None,
               x: str | None = None, source: str = "DataFrame",
               label: str | None = None, relative_error: float | None = None) -> Dataset:
    """A :class:`Dataset` from a DataFrame.

    Parameters
    ----------
    frame : pandas.DataFrame
        One row per x value.
    protocol : str
        Protocol name (``"Startup"``, ``"FlowCurve"``, ...).
    settings, fixed : dict, optional
        Protocol settings the data do not determine; parameters fixed for this data set.
    columns : list of str, optional
        The columns to fit.  Default: every column that is not an axis (``strain``,
        ``time``, ``rate``, ``frequency``, ``amplitude``; a creep's ``strain`` and
        ``rate`` are observables) or an error; if some of them carry errors, only those (a
        warning names the others); columns the model does not output are then left out
        with a warning too.
    x : str, optional
        The x column (default: the first of the protocol's allowed x columns present).
    source : str
        Quoted in error messages (the file name when read from a file).
    label : str, optional
        Name for figures and output files.
    relative_error : float, optional
        For data without ``<name>_error`` columns whose noise is relative (data spanning
        decades, e.g. a flow curve): the standard error of every fitted column is
        ``relative_error * |value|`` (:func:`relative_errors`).  Not with error columns.
    """
    names = [str(c).strip() for c in frame.columns]
    frame = frame.set_axis(names, axis=1)
    try:
        allowed = fittable_class(protocol).axes
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    if x is None:
        x = next((c for c in allowed if c in names), None)
        if x is None:
            raise ValueError(f"{source}: missing x column; {protocol} data need one of "
                             f"{list(allowed)} (columns present: {names})")
    elif x not in names:
        raise ValueError(f"{source}: missing x column {x!r} (columns present: {names})")
    if len(set(names)) != len(names):
        dup = sorted({c for c in names if names.count(c) > 1})
        raise ValueError(f"{source}: duplicate column name(s) {dup}")
    explicit = columns is not None
    if columns is None:
        axes = axis_columns(protocol)
        columns = [c for c in names if c not in axes and c != x and not c.endswith("_error")]
        with_errors = [c for c in columns if c + "_error" in names]
        if with_errors and len(with_errors) < len(columns):
            left = [c for c in columns if c not in with_errors]
            warnings.warn(f"{source}: column(s) {left} have no '<name>_error' column and are "
                          f"not fitted (the others carry errors); list them in 'columns' "
                          f"with errors to fit them", stacklevel=2)
            columns = with_errors
    columns = list(columns)
    for c in columns:
        if c not in names:
            raise ValueError(f"{source}: missing column {c!r} (columns present: {names})")
    for c in names:
        if c.endswith("_error") and c[:-6] not in names:
            raise ValueError(f"{source}: column {c!r} has no observed column {c[:-6]!r}")
    observed = {c: _numeric(frame, c, source) for c in columns}
    errors = {c: _numeric(frame, c + "_error", source) for c in columns
              if c + "_error" in names}
    if relative_error is not None:
        if errors:
            raise ValueError(f"{source}: give '<name>_error' columns or relative_error, not "
                             f"both (error columns: {[c + '_error' for c in errors]})")
        errors = relative_errors(observed, relative_error, source)
    return Dataset(protocol, x, _numeric(frame, x, source), observed, errors,
                   dict(settings or {}), dict(fixed or {}), source, label,
                   explicit_columns=explicit)


def load_dataset(path: str | Path, protocol: str, *, sheet: str | int | None = None,
                 **kwargs) -> Dataset:
    """Read ``path`` (:func:`read_table`) and make a :class:`Dataset`
    (:func:`from_frame` keywords).
    """
    kwargs.setdefault("label", Path(path).stem)
    return from_frame(read_table(path, sheet), protocol, source=str(path), **kwargs)


def _protocol_of(result) -> dict | None:
    proto = getattr(result, "protocol", None)
    if isinstance(proto, Mapping):
        return dict(proto)
    info = getattr(result, "info", None) or {}
    proto = info.get("protocol")
    return dict(proto) if isinstance(proto, Mapping) else None


def from_result(result, columns: Iterable[str], *, errors: Mapping | None = None,
                protocol: str | None = None, settings: Mapping | None = None,
                fixed: Mapping | None = None, x: str | None = None,
                source: str = "result", label: str | None = None) -> Dataset:
    """A :class:`Dataset` from a result (e.g. a vertex-model run).

    The protocol and its settings are read from the result (``result.protocol`` or
    ``result.info["protocol"]``) unless given.  A flow curve's ``info["stress_error"]``
    gives ``shear_stress`` errors when ``errors`` does not.

    Parameters
    ----------
    result : Response, FlowCurveResponse or another result with ``columns()``
    columns : list of str
        The columns to fit, e.g. ``["shear_stress", "perimeter", "orientation_xy"]``.
    errors : dict of str to ndarray, optional
        Standard errors per column.
    protocol, settings, fixed, x, source, label
        As in :func:`from_frame`.
    """
    proto = _protocol_of(result)
    if protocol is None:
        if proto is None or "name" not in proto:
            raise ValueError(f"{source}: the result does not name its protocol; pass "
                             f"protocol=...")
        protocol = proto["name"]
    if settings is None:
        settings = {k: v for k, v in (proto or {}).items() if k not in _FROM_X}
        if "strain" in x_columns(protocol) and "rate" not in settings:   # a startup's rate
            flow = getattr(result, "flow", None) or {}
            if flow.get("rate") is not None:
                settings["rate"] = float(flow["rate"])
    cols = result_columns(result)
    allowed = x_columns(protocol)
    x = x or next((c for c in allowed if c in cols), None)
    if x is None:
        raise ValueError(f"{source}: the result has no x column from {list(allowed)}")
    columns = list(columns)
    errors = dict(errors or {})
    stress_error = (getattr(result, "info", None) or {}).get("stress_error")
    if stress_error is not None and "shear_stress" in columns and "shear_stress" not in errors:
        errors["shear_stress"] = np.asarray(stress_error, dtype=float)[:, 0, 1]
    missing = [c for c in columns if c not in cols]
    if missing:
        raise ValueError(f"{source}: missing column(s) {missing}; available: {sorted(cols)}")
    return Dataset(protocol, x, cols[x], {c: cols[c] for c in columns}, errors,
                   dict(settings), dict(fixed or {}), source, label)


def from_store(store, columns: Iterable[str], *, select: Mapping | None = None,
               average: str = "seed", error_floor: float = 0.0, protocol: str | None = None,
               settings: Mapping | None = None, fixed: Iterable[str] | Mapping = ("p0",),
               label: str | None = None) -> list[Dataset]:
    """Data sets from a sweep store, averaged over seeds: one per remaining grid point.

    Parameters
    ----------
    store : str, Path or an opened store
        A :mod:`rheoframe.sweep` store directory (or the object ``rheoframe.sweep.open``
        returns).
    columns : list of str
        The result columns to fit.
    select : dict, optional
        Keep only grid points with these parameter values (e.g. ``{"p0": 3.6}``).
    average : str or None
        Grid axis averaged over (default ``"seed"``); the standard error of the mean
        across it (``std / sqrt(k)``, ``k >= 2``) is the data error.  With one value the
        data carry no errors.
    error_floor : float
        Lower bound on every error, as a fraction of the column's range (``>= 0``; keeps a
        point where the seeds agree by chance from dominating the fit).
    protocol, settings
        As in :func:`from_result` (default: read from the results).
    fixed : list of str or dict
        Grid parameters that become per-data-set fixed model parameters (default ``p0``);
        a dict maps a grid name to a model parameter name.
    label : str, optional
        Prefix of each data set's label.
    """
    if not error_floor >= 0:
        raise ValueError(f"error_floor = {error_floor!r} must be >= 0")
    if isinstance(store, str | Path):
        from rheoframe import sweep as _sweep

        source = str(store)
        store = _sweep.open(store)
    else:
        source = getattr(store, "path", "store")
    rename = dict(fixed) if isinstance(fixed, Mapping) else {k: k for k in fixed}
    groups: dict[tuple, list] = {}
    for params, result in store.results():
        if select and any(not np.isclose(float(params.get(k, np.nan)), float(v))
                          for k, v in select.items()):
            continue
        key = tuple(sorted((k, v) for k, v in params.items() if k != average))
        groups.setdefault(key, []).append(result)
    if not groups:
        raise ValueError(f"{source}: no finished results match {dict(select or {})}")
    columns = list(columns)
    datasets = []
    for key, results in groups.items():
        params = dict(key)
        first = from_result(results[0], columns, protocol=protocol, settings=settings,
                            source=source)
        stack = {c: np.stack([result_columns(r)[c] for r in results]) for c in columns}
        observed = {c: v.mean(axis=0) for c, v in stack.items()}
        errors = {}
        if len(results) >= 2:
            for c, v in stack.items():
                err = v.std(axis=0, ddof=1) / np.sqrt(len(results))
                floor = error_floor * np.ptp(observed[c])
                errors[c] = np.maximum(err, max(floor, np.finfo(float).tiny))
        elif first.errors:
            errors = first.errors
        name = "_".join(f"{k}{params[k]:g}" for k in rename if k in params)
        datasets.append(Dataset(first.protocol, first.x_name, first.x, observed, errors,
                                first.settings,
                                {rename[k]: params[k] for k in rename if k in params},
                                f"{source} {params}", f"{label or first.protocol}_{name}"))
    return datasets
