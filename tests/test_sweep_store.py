"""The sweep store without Dask: tasks executed in-process into a store directory.

Stored results must equal direct protocol runs bit for bit, the store must refuse a changed
spec (or take an extension without recomputing), and failures must be recorded and retried.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import rheoframe as rf
import rheoframe.sweep as rs
from rheoframe.material import Material
from rheoframe.sweep.store import Store
from rheoframe.sweep.task import execute

STARTUP = {"name": "Startup", "rate": 0.5, "strain": 3.0, "n": 31}


class Flaky(Material):
    """A Maxwell material that raises while the file ``flag`` exists, if ``relaxation_time``
    equals ``fail_at`` (a failure that a retry can cure)."""

    def __init__(self, relaxation_time: float = 1.0, flag: str = "", fail_at: float = 2.0):
        self._inner = rf.models.Maxwell(relaxation_time=relaxation_time)
        self.flag, self.fail_at = flag, fail_at

    @property
    def parameters(self) -> dict:
        return dict(self._inner.parameters, flag=self.flag, fail_at=self.fail_at)

    def respond(self, flow, times, **options):
        if Path(self.flag).exists() and self._inner.parameters["relaxation_time"] == self.fail_at:
            raise RuntimeError(f"flaky at relaxation_time = {self.fail_at}")
        return self._inner.respond(flow, times, **options)


def run_inline(sweep: rs.Sweep, root: Path, **options) -> Store:
    """What the driver does, without Dask: prepare the store, execute every task."""
    store = Store.prepare(root, sweep)
    for task in sweep.validate():
        execute(task, str(root), **options)
    return store


def assert_same_result(stored, direct) -> None:
    assert type(stored) is type(direct)
    assert np.array_equal(stored.stress, direct.stress)
    assert stored.fields.keys() == direct.fields.keys()
    for name in direct.fields:
        assert np.array_equal(stored[name], direct[name]), name
    for axis in direct._axes:
        assert np.array_equal(getattr(stored, axis), getattr(direct, axis)), axis
    assert stored.parameters == direct.parameters


@pytest.fixture(scope="module")
def maxwell_store(tmp_path_factory):
    root = tmp_path_factory.mktemp("maxwell") / "store"
    sweep = rs.Sweep("Maxwell", grid={"relaxation_time": [0.5, 2.0], "modulus": [1.0, 3.0, 5.0]},
                     protocol=STARTUP)
    return sweep, run_inline(sweep, root)


def test_results_equal_direct_runs_in_grid_order(maxwell_store):
    sweep, store = maxwell_store
    points = []
    for point, result in rs.open(store.root).results():
        direct = rf.protocols.Startup(rate=0.5, strain=3.0, n=31).run(
            rf.models.Maxwell(**point))
        assert_same_result(result, direct)
        points.append(point)
    assert points == [t.point for t in sweep.tasks()]
    assert store.status() == {"total": 6, "done": 6, "failed": 0, "running": 0, "pending": 0,
                              "partial": 0, "failures": []}
    leftovers = [p for p in store.root.rglob("*") if p.name.endswith(".tmp")]
    assert leftovers == [] and not any((store.root / "running").iterdir())


def test_to_xarray_dims_coords_and_values(maxwell_store):
    _, store = maxwell_store
    ds = rs.open(store.root).to_xarray()
    assert ds["stress_xy"].dims == ("relaxation_time", "modulus", "strain")
    assert ds.sizes == {"relaxation_time": 2, "modulus": 3, "strain": 31}
    assert ds["relaxation_time"].values.tolist() == [0.5, 2.0]
    assert ds["modulus"].values.tolist() == [1.0, 3.0, 5.0]
    assert bool(ds["done"].all())
    assert json.loads(ds.attrs["spec"])["protocol"]["name"] == "Startup"
    direct = rf.protocols.Startup(rate=0.5, strain=3.0, n=31).run(
        rf.models.Maxwell(relaxation_time=2.0, modulus=3.0))
    assert np.array_equal(ds["strain"].values, direct.strain)
    row = ds.sel(relaxation_time=2.0, modulus=3.0)
    for name, column in direct.columns().items():
        if name != "strain":
            assert np.array_equal(row[name].values, column), name
    # independent check of the physics that went through: Maxwell startup at rate gd
    # sigma_xy = G tau gd (1 - exp(-t / tau))
    t = direct.time
    assert np.allclose(row["stress_xy"].values, 3.0 * 2.0 * 0.5 * (1 - np.exp(-t / 2.0)),
                       rtol=1e-6, atol=1e-9)


def test_to_dataframe_is_long(maxwell_store):
    _, store = maxwell_store
    frame = rs.open(store.root).to_dataframe()
    assert list(frame.columns[:3]) == ["relaxation_time", "modulus", "strain"]
    assert len(frame) == 6 * 31
    sub = frame[(frame.relaxation_time == 0.5) & (frame.modulus == 5.0)]
    direct = rf.protocols.Startup(rate=0.5, strain=3.0, n=31).run(
        rf.models.Maxwell(relaxation_time=0.5, modulus=5.0))
    assert np.array_equal(sub["stress_xy"].to_numpy(), direct.shear_stress)


def test_unfinished_tasks_are_nan_and_counted(tmp_path):
    sweep = rs.Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0, 2.0]}, protocol=STARTUP)
    store = Store.prepare(tmp_path / "s", sweep)
    tasks = sweep.tasks()
    execute(tasks[1], str(store.root))
    ds = store.to_xarray()
    assert ds["done"].values.tolist() == [False, True, False]
    assert np.isnan(ds["stress_xy"].values[[0, 2]]).all()
    assert np.isfinite(ds["stress_xy"].values[1]).all()
    # a live marker (this process) counts as running, one of a dead process does not
    store.mark_running(tasks[0].key, tasks[0].point)
    dead = {"key": tasks[2].key, "point": tasks[2].point, "host": os.uname().nodename,
            "pid": 2**22 + 12345, "heartbeat": 0.0}
    (store.root / "running" / f"{tasks[2].key}.json").write_text(json.dumps(dead))
    status = store.status()
    assert (status["total"], status["done"], status["running"], status["pending"]) == (3, 1, 1, 1)


def test_one_point_flow_curves_on_a_rate_axis_drop_the_result_axis(tmp_path):
    rates = [0.1, 1.0, 10.0]
    sweep = rs.Sweep.from_dict({"material": {"model": "Maxwell"},
                                "grid": {"relaxation_time": [1.0, 2.0],
                                         "protocol": {"rates": rates}},
                                "protocol": {"name": "FlowCurve", "rates": [1.0]}})
    ds = run_inline(sweep, tmp_path / "s").to_xarray()
    assert ds["stress_xy"].dims == ("relaxation_time", "protocol.rates")
    whole = rf.protocols.FlowCurve(rates=rates).run(rf.models.Maxwell(relaxation_time=2.0))
    assert np.array_equal(ds["stress_xy"].sel(relaxation_time=2.0).values, whole.shear_stress)
    assert np.array_equal(ds["rate"].sel(relaxation_time=2.0).values, rates)


def test_failures_are_recorded_and_retried(tmp_path):
    flag = tmp_path / "fail-now"
    flag.touch()
    sweep = rs.Sweep("test_sweep_store:Flaky", grid={"relaxation_time": [1.0, 2.0, 3.0]},
                     settings={"flag": str(flag)}, protocol=STARTUP)
    store = run_inline(sweep, tmp_path / "s")
    status = store.status()
    assert (status["done"], status["failed"], status["pending"]) == (2, 1, 0)
    (failure,) = status["failures"]
    assert failure["point"] == {"relaxation_time": 2.0}
    assert failure["error"] == "RuntimeError: flaky at relaxation_time = 2.0"
    assert "Traceback" in store.failure(failure["key"])["traceback"]
    assert [p for p, _ in store.results()] == [{"relaxation_time": 1.0},
                                               {"relaxation_time": 3.0}]
    flag.unlink()
    run_inline(sweep, store.root)
    assert store.status()["done"] == 3 and store.failure(failure["key"]) is None


def test_changed_spec_is_refused_and_extension_keeps_results(tmp_path):
    root = tmp_path / "s"
    sweep = rs.Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0]}, protocol=STARTUP)
    store = run_inline(sweep, root)
    stamps = {p.name: p.stat().st_mtime_ns for p in (root / "results").iterdir()}
    for changed in (
        rs.Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0]},
                 protocol=dict(STARTUP, rate=1.0)),
        rs.Sweep("Maxwell", grid={"relaxation_time": [0.5]}, protocol=STARTUP),
        rs.Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0]}, protocol=STARTUP,
                 settings={"modulus": 2.0}),
        rs.Sweep("FluidityMaxwell", grid={"relaxation_time": [0.5, 1.0]}, protocol=STARTUP),
    ):
        with pytest.raises(ValueError, match="holds a different sweep"):
            Store.prepare(root, changed)
    assert rs.open(root).sweep == sweep                  # a refusal changes nothing
    bigger = rs.Sweep("Maxwell", grid={"relaxation_time": [0.25, 0.5, 1.0]}, protocol=STARTUP)
    run_inline(bigger, root)
    assert store.status()["total"] == 3 and store.status()["done"] == 3
    assert rs.open(root).sweep == bigger
    assert all((root / "results" / n).stat().st_mtime_ns == s for n, s in stamps.items())
    assert [p for p, _ in store.results()] == [{"relaxation_time": v} for v in (0.25, 0.5, 1.0)]
    manifest = json.loads((root / "sweep.json").read_text())
    assert manifest["history"] == [sweep.to_dict()]
    manifest["rheoframe"] = "0.0.0"
    (root / "sweep.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="made by rheoframe 0.0.0"):
        Store.prepare(root, bigger)


def test_open_needs_a_store(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a sweep store"):
        rs.open(tmp_path)
    (tmp_path / "notes.txt").write_text("mine")
    sweep = rs.Sweep("Maxwell", protocol=STARTUP)
    with pytest.raises(ValueError, match="non-empty directory without sweep.json"):
        Store.prepare(tmp_path, sweep)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_cli_status_and_exports(maxwell_store, tmp_path, capsys):
    import xarray as xr

    from rheoframe.apps.cli import main

    _, store = maxwell_store
    main(["sweep", "status", str(store.root), "--json"])
    status = json.loads(capsys.readouterr().out)
    assert {k: status[k] for k in ("total", "done", "failed", "running")} == {
        "total": 6, "done": 6, "failed": 0, "running": 0}
    assert status["failures"] == []
    main(["sweep", "export", str(store.root), "--netcdf", str(tmp_path / "s.nc")])
    with xr.open_dataset(tmp_path / "s.nc") as back:
        expected = store.to_xarray()
        assert np.array_equal(back["stress_xy"].values, expected["stress_xy"].values)
        assert back["stress_xy"].dims == expected["stress_xy"].dims
    main(["sweep", "export", str(store.root), "--csv", str(tmp_path / "csv")])
    import pandas as pd

    index = pd.read_csv(tmp_path / "csv" / "index.csv")
    assert len(index) == 6 and list(index.columns) == ["relaxation_time", "modulus", "file"]
    first = pd.read_csv(tmp_path / "csv" / index.file[0])
    direct = rf.protocols.Startup(rate=0.5, strain=3.0, n=31).run(
        rf.models.Maxwell(relaxation_time=0.5, modulus=1.0))
    assert np.allclose(first["stress_xy"], direct.shear_stress, rtol=1e-15, atol=0)


def test_vertex_flow_curve_task_checkpoints_each_run_and_equals_direct(tmp_path, monkeypatch):
    from rheoframe.models.vertex import VertexModel

    protocol = {"name": "FlowCurve", "rates": [1e-2, 3e-2], "options": {"strain": 2.0, "n": 21}}
    sweep = rs.Sweep("VertexModel", grid={"p0": [3.8]}, settings={"n_cells": 16},
                     protocol=protocol)
    (task,) = sweep.tasks()
    store = Store.prepare(tmp_path / "s", sweep)
    seen = []
    real_save = Store.checkpoint_path

    def spy(self, key, call=0):
        seen.append(call)
        return real_save(self, key, call)

    monkeypatch.setattr(Store, "checkpoint_path", spy)
    outcome = execute(task, str(store.root), checkpoint_interval=1e-3)
    monkeypatch.undo()
    assert outcome["status"] == "done", outcome
    assert sorted(set(seen)) == [0, 1]                  # one checkpoint file per rate
    assert not any((store.root / "checkpoints").iterdir())   # dropped once the result is in
    direct = rf.protocols.FlowCurve(rates=[1e-2, 3e-2], options={"strain": 2.0, "n": 21}).run(
        VertexModel(p0=3.8, n_cells=16))
    ((point, stored),) = store.results()
    assert point == {"p0": 3.8}
    assert_same_result(stored, direct)
    assert stored.model == "VertexModel"


# --- issue 16 items 12 and 15 ------------------------------------------------------------------

def test_a_failed_vertex_task_keeps_its_partial_result(tmp_path, monkeypatch):
    from rheoframe.models.vertex import StepStallError
    from rheoframe.models.vertex import run as run_module

    advance, calls = run_module.advance, {"n": 0}

    def stalling(system, time, *args):
        calls["n"] += 1
        if calls["n"] == 4:
            raise StepStallError("injected stall")
        return advance(system, time, *args)

    monkeypatch.setattr(run_module, "advance", stalling)
    sweep = rs.Sweep("VertexModel", grid={"p0": [3.9]}, settings={"n_cells": 16},
                     protocol={"name": "Startup", "rate": 0.2, "strain": 0.4, "n": 11})
    (task,) = sweep.tasks()
    store = Store.prepare(tmp_path / "s", sweep)
    assert execute(task, str(store.root))["status"] == "failed"
    record = store.failure(task.key)
    assert record["error"].startswith("StepStallError: Startup(rate=0.2")
    assert record["partial"] == f"failed/{task.key}.partial.npz"
    partial = rf.load(store.root / record["partial"])
    assert partial.time.size == 4 and partial.info["partial"] is True
    monkeypatch.undo()                                         # the retry succeeds ...
    assert execute(task, str(store.root))["status"] == "done"
    assert not store.partial_path(task.key).exists()           # ... and drops the partial


def test_a_store_that_is_a_file_is_named(tmp_path, capsys):
    from rheoframe.apps.cli import main

    target = tmp_path / "store"
    target.write_text("a file")
    sweep = rs.Sweep("Maxwell", protocol=STARTUP)
    with pytest.raises(NotADirectoryError, match=f"^store {target} is a file, not a directory"):
        Store.prepare(target, sweep)
    with pytest.raises(NotADirectoryError, match=f"^{target} is a file, not a sweep store"):
        rs.open(target)
    spec = tmp_path / "spec.toml"
    spec.write_text('[material]\nmodel = "Maxwell"\n[protocol]\nname = "Startup"\nrate = 1.0\n'
                    'strain = 1.0\nn = 5\n')
    for argv, problem in (
        (["sweep", "run", str(spec), "--store", str(target), "--quiet"],
         f"store {target} is a file, not a directory"),
        (["sweep", "status", str(target)], f"{target} is a file, not a sweep store"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"rheoframe sweep: error: {problem}") and err.count("\n") == 1


def test_export_targets_are_checked_first(maxwell_store, tmp_path, capsys):
    from rheoframe.apps.cli import main

    _, store = maxwell_store
    target = tmp_path / "taken"
    target.write_text("a file")
    for argv, problem in (
        (["--csv", str(target)], f"--csv {target} is a file, not a directory"),
        (["--netcdf", str(tmp_path)], f"--netcdf {tmp_path} is a directory, not a file"),
        (["--netcdf", str(target / "s.nc")], f"{target} is a file, not a directory"),
    ):
        assert main(["sweep", "export", str(store.root), *argv]) == 2
        err = capsys.readouterr().err
        assert problem in err and err.count("\n") == 1, err
