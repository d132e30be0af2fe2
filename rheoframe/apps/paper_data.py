"""The compact record of ``rheoframe paper``'s vertex runs: seed-averaged curves with their
errors as CSV, so the fit can be redone from these files alone (``--from-data DIR``), without
the sweep store.

Files in the directory (``DIR/data`` of every ``rheoframe paper`` run):

- ``startup.csv``: ``p0, strain, <obs>, <obs>_error`` for the startup at ``startup_rate``;
- ``flow.csv``: ``p0, rate, <obs>, <obs>_error``, the steady means of every run;
- ``rest.csv``: ``p0, perimeter, perimeter_error, initial_modulus`` (the rest shape index and
  the startup's initial slope ``d Sigma / d gamma``);
- ``settings.json``: the :class:`~rheoframe.apps.paper.PaperSettings` and the cost of the runs
  (:func:`sweep_cost`).

``<obs>`` are ``shear_stress`` (``kA A0^2``), ``orientation_xy`` and ``perimeter``
(dimensionless); errors are the seeds' standard errors (see :func:`~rheoframe.apps.paper.collect`).
Numbers are written with 17 significant digits, so a fit from the files is the fit from the
store, bit for bit.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rheoframe.apps.paper import PaperSettings

__all__ = ["OBSERVABLES", "save_data", "load_data", "subset_data", "sweep_cost"]

#: The seed-averaged observables of every curve.
OBSERVABLES = ("shear_stress", "orientation_xy", "perimeter")
_FORMAT = "%.17g"


def sweep_cost(store) -> dict:
    """CPU cost of the finished runs of a sweep store (each run on one core).

    Returns
    -------
    dict
        ``cpu_hours`` (sum of the runs' wall times, hours), ``runs``, ``t1_count`` (all
        runs) and ``steps`` (all runs).
    """
    seconds, runs, t1, steps = 0.0, 0, 0, 0
    for _point, result in store.results():
        info = result.info
        seconds += float(info.get("wall_time", 0.0))
        t1 += int(info.get("t1_count", 0))
        steps += int(info.get("steps", 0))
        runs += 1
    return {"cpu_hours": seconds / 3600.0, "runs": runs, "t1_count": t1, "steps": steps}


def _frame(curves: dict, axis: str):
    import pandas as pd

    frames = []
    for p0, cur in curves.items():
        columns = {"p0": np.full(len(cur[axis]), float(p0)), axis: np.asarray(cur[axis])}
        for name in OBSERVABLES:
            columns[name], columns[f"{name}_error"] = (np.asarray(v) for v in cur[name])
        frames.append(pd.DataFrame(columns))
    return pd.concat(frames, ignore_index=True)


def save_data(data: dict, settings, directory: str | Path, cost: dict | None = None
              ) -> list[Path]:
    """Write the seed-averaged vertex data of :func:`~rheoframe.apps.paper.collect`.

    Parameters
    ----------
    data : dict
        ``collect``'s result (``startup``, ``flow``, ``rest``, ``g0``).
    settings : PaperSettings
        The settings that made it.
    directory : str or Path
        Created if missing; its files are replaced atomically one by one.
    cost : dict, optional
        :func:`sweep_cost` of the store, kept in ``settings.json``.

    Returns
    -------
    list of Path
        The files written.
    """
    import pandas as pd

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    p0s = sorted(data["rest"])
    rest = pd.DataFrame({"p0": p0s,
                         "perimeter": [data["rest"][p][0] for p in p0s],
                         "perimeter_error": [data["rest"][p][1] for p in p0s],
                         "initial_modulus": [data["g0"].get(p, np.nan) for p in p0s]})
    tables = {"startup.csv": _frame(data["startup"], "strain"),
              "flow.csv": _frame(data["flow"], "rate"), "rest.csv": rest}
    paths = []
    for name, frame in tables.items():
        path = directory / name
        frame.to_csv(path.with_suffix(".tmp"), index=False, float_format=_FORMAT)
        path.with_suffix(".tmp").replace(path)
        paths.append(path)
    record = {"settings": {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in asdict(settings).items()},
              "cost": cost or {}}
    path = directory / "settings.json"
    path.with_suffix(".tmp").write_text(json.dumps(record, indent=1) + "\n")
    path.with_suffix(".tmp").replace(path)
    return [*paths, path]


def _curves(frame, axis: str) -> dict:
    out = {}
    for p0, rows in frame.groupby("p0", sort=False):     # the order written: the fit's
        cur = {axis: rows[axis].to_numpy()}
        for name in OBSERVABLES:
            cur[name] = (rows[name].to_numpy(), rows[f"{name}_error"].to_numpy())
        out[round(float(p0), 6)] = cur
    return out


def load_data(directory: str | Path) -> tuple[dict, PaperSettings, dict]:
    """Read what :func:`save_data` wrote.

    Returns
    -------
    data : dict
        As :func:`~rheoframe.apps.paper.collect` returns it.
    settings : PaperSettings
        The settings of the runs.
    cost : dict
        :func:`sweep_cost` of the runs (empty if unknown).

    Raises
    ------
    FileNotFoundError
        Naming the directory and the missing file.
    """
    import pandas as pd

    from rheoframe.apps.paper import PaperSettings

    directory = Path(directory)
    for name in ("startup.csv", "flow.csv", "rest.csv", "settings.json"):
        if not (directory / name).is_file():
            raise FileNotFoundError(f"{directory}: no {name} (expected the files "
                                    f"'rheoframe paper' writes under OUT/data)")
    record = json.loads((directory / "settings.json").read_text())
    fields = dict(record["settings"])
    for name in ("p0s", "rates"):
        fields[name] = tuple(fields[name])
    settings = PaperSettings(**fields)
    rest = pd.read_csv(directory / "rest.csv")
    data = {"startup": _curves(pd.read_csv(directory / "startup.csv"), "strain"),
            "flow": _curves(pd.read_csv(directory / "flow.csv"), "rate"),
            "rest": {round(float(r.p0), 6): (float(r.perimeter), float(r.perimeter_error))
                     for r in rest.itertuples()},
            "g0": {round(float(r.p0), 6): float(r.initial_modulus) for r in rest.itertuples()}}
    return data, settings, record.get("cost", {})


def subset_data(directory: str | Path, out: str | Path, p0s, rates) -> Path:
    """Write the part of a data directory that a run of fewer ``p0`` and rates would have
    made: the same seed-averaged curves, only those points.

    Every curve of :func:`~rheoframe.apps.paper.collect` is the average over the seeds of one
    ``(p0, rate)`` alone, so a subset of the files is bit for bit the record of a run of
    just that subset (same tiling size, seeds, strain and vertex settings).  The finite-size
    study uses it to compare sizes on the grid the largest size could afford.

    Parameters
    ----------
    directory : str or Path
        A data directory (:func:`save_data`).
    out : str or Path
        Where to write the subset (created if missing).
    p0s : sequence of float
        The ``p0`` values to keep (at least 2), each present in ``directory``.
    rates : sequence of float
        The flow-curve rates to keep, each present in ``directory``; the startup rate is
        always kept (its runs are the startup curves).

    Returns
    -------
    Path
        ``out``.  Its ``settings.json`` has the subset's ``p0s`` and ``rates``; its cost is
        ``{"subset_of": <directory>, "cpu_hours_of_all": <the whole run's>}``.

    Raises
    ------
    ValueError
        Naming a ``p0`` or rate that ``directory`` does not hold.
    """
    from dataclasses import replace

    data, settings, cost = load_data(directory)
    keep = [round(float(p), 6) for p in p0s]
    missing = [p for p in keep if p not in data["startup"]]
    if missing:
        raise ValueError(f"p0s: {missing} not in {directory} (it holds "
                         f"{sorted(data['startup'])})")
    held = set(settings.all_rates)
    absent = [float(r) for r in rates if float(r) not in held]
    if absent:
        raise ValueError(f"rates: {absent} not in {directory} (it holds {sorted(held)})")
    sub = replace(settings, p0s=tuple(float(p) for p in p0s),
                  rates=tuple(float(r) for r in rates))
    wanted = set(sub.all_rates)
    order = [p for p in data["startup"] if p in keep]          # the fit's order, kept
    flow = {}
    for p in order:
        cur = data["flow"][p]
        mask = np.isin(cur["rate"], sorted(wanted))
        flow[p] = {"rate": cur["rate"][mask],
                   **{name: tuple(v[mask] for v in cur[name]) for name in OBSERVABLES}}
    subset = {"startup": {p: data["startup"][p] for p in order}, "flow": flow,
              "rest": {p: data["rest"][p] for p in order},
              "g0": {p: data["g0"][p] for p in order}}
    save_data(subset, sub, out, {"subset_of": str(directory),
                                 "cpu_hours_of_all": cost.get("cpu_hours")})
    return Path(out)
