"""Sweeps on Dask: a local cluster, kill -9 of the driver, and a real scheduler with two
workers, one SIGKILLed mid-sweep.  Every stored result must equal a direct protocol run bit
for bit, and nothing that finished may be recomputed.

Everything binds to 127.0.0.1, is bounded in time, and is stopped in a ``finally``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import rheoframe as rf
import rheoframe.sweep as rs
from rheoframe.models.vertex import VertexModel

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent
TESTS = Path(__file__).resolve().parent
RATE, STRAIN, N_OUT = 1e-3, 5.0, 11


def vertex_spec(path: Path, p0: list[float], seeds: list[int], n_cells: int = 16) -> Path:
    path.write_text(
        f"[material]\nmodel = \"VertexModel\"\nn_cells = {n_cells}\n\n"
        f"[grid]\np0 = {p0}\nseed = {seeds}\n\n"
        f"[protocol]\nname = \"Startup\"\nrate = {RATE!r}\nstrain = {STRAIN!r}\nn = {N_OUT}\n")
    return path


def direct(point: dict, n_cells: int = 16):
    return rf.protocols.Startup(rate=RATE, strain=STRAIN, n=N_OUT).run(
        VertexModel(n_cells=n_cells, **point))


def assert_bitwise(stored, reference) -> None:
    assert np.array_equal(stored.stress, reference.stress)
    assert np.array_equal(stored.time, reference.time)
    assert np.array_equal(stored.strain, reference.strain)
    assert stored.fields.keys() == reference.fields.keys()
    for name in reference.fields:
        assert np.array_equal(stored[name], reference[name]), name


def wait_for(condition, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


def partial_task(root: Path) -> bool:
    """At least one task finished and an unfinished one has a checkpoint."""
    done = {p.stem for p in (root / "results").glob("*.npz")}
    ckpt = {p.name.split(".")[0] for p in (root / "checkpoints").glob("*.npz")}
    return bool(done) and bool(ckpt - done)


def stop(procs: list[subprocess.Popen]) -> None:
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    for proc in procs:
        proc.wait(timeout=30)


def env() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(TESTS), *filter(None, [os.environ.get("PYTHONPATH")])]))


@pytest.fixture(scope="module")
def cluster():
    """A local cluster of two single-threaded worker processes, shared by the tests here."""
    from rheoframe.sweep.run import local_cluster

    direct({"p0": 3.8, "seed": 0})                       # warm the compile cache first
    with local_cluster(2) as local:
        assert local.scheduler_address.startswith("tcp://127.0.0.1:")
        yield local.scheduler_address


def test_local_cluster_sweep_equals_direct_runs(tmp_path, cluster, capsys):
    points = [{"p0": p, "seed": s} for p in (3.7, 3.9) for s in (0, 1)]
    references = [direct(p) for p in points]
    sweep = rs.Sweep.from_file(vertex_spec(tmp_path / "s.toml", [3.7, 3.9], [0, 1]))
    store = sweep.run(tmp_path / "store", scheduler=cluster, progress=True)
    assert store.status()["done"] == 4
    err = capsys.readouterr().err                        # the tqdm bars (per task as well)
    assert "sweep: 100%" in err and "4/4" in err
    results = list(rs.open(store.root).results())
    assert [p for p, _ in results] == points
    for (_, stored), reference in zip(results, references, strict=True):
        assert_bitwise(stored, reference)
    ds = store.to_xarray()
    assert ds["stress_xy"].dims == ("p0", "seed", "strain") and ds.sizes["strain"] == N_OUT


def test_failures_go_on_and_retry_through_the_driver(tmp_path, cluster):
    flag = tmp_path / "fail-now"
    flag.touch()
    sweep = rs.Sweep("test_sweep_store:Flaky", grid={"relaxation_time": [1.0, 2.0, 3.0]},
                     settings={"flag": str(flag)},
                     protocol={"name": "Startup", "rate": 0.5, "strain": 3.0, "n": 31})
    root = tmp_path / "store"
    assert sweep.run(root, scheduler=cluster, progress=False).status()["failed"] == 1
    flag.unlink()
    status = sweep.run(root, scheduler=cluster, progress=False).status()    # failed tasks stay
    assert (status["done"], status["failed"]) == (2, 1)
    status = sweep.run(root, scheduler=cluster, progress=False, retry_failed=True).status()
    assert (status["done"], status["failed"]) == (3, 0)


def test_kill_9_of_the_driver_then_rerun(tmp_path):
    points = [{"p0": p, "seed": 0} for p in (3.7, 3.75, 3.8, 3.85)]
    references = [direct(p) for p in points]
    spec = vertex_spec(tmp_path / "s.toml", [3.7, 3.75, 3.8, 3.85], [0])
    root = tmp_path / "store"
    command = [str(BIN / "rheoframe"), "sweep", "run", str(spec), "--store", str(root),
               "--workers", "1", "--checkpoint-interval", "0.05", "--quiet"]
    driver = subprocess.Popen(command, start_new_session=True, env=env(),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: (root / "results").is_dir() and partial_task(root), 120,
                 "a finished task and a checkpointed one")
        os.killpg(driver.pid, signal.SIGKILL)      # the driver and its local workers
        driver.wait(timeout=30)
    finally:
        stop([driver])
    before = {p.name: p.stat().st_mtime_ns for p in (root / "results").glob("*.npz")}
    partial = {p.name.split(".")[0] for p in (root / "checkpoints").glob("*.npz")}
    partial -= {Path(n).stem for n in before}
    status = json.loads(subprocess.run(
        [str(BIN / "rheoframe"), "sweep", "status", str(root), "--json"], env=env(),
        capture_output=True, text=True, timeout=60, check=True).stdout)
    assert status["done"] == len(before) and status["total"] == 4 and status["running"] == 0
    subprocess.run(command, env=env(), timeout=300, check=True, capture_output=True)
    store = rs.open(root)
    assert store.status()["done"] == 4
    after = {p.name: p.stat().st_mtime_ns for p in (root / "results").glob("*.npz")}
    assert all(after[n] == s for n, s in before.items())          # nothing recomputed
    tasks = {t.key: t for t in store.tasks()}
    for key in partial:                                           # continued, not restarted
        assert store.load_result(key).info["resumed_from"] is not None
    assert not any((root / "checkpoints").glob("*.npz"))
    for (point, stored), reference in zip(store.results(), references, strict=True):
        assert point in [t.point for t in tasks.values()]
        assert_bitwise(stored, reference)


def test_real_scheduler_two_workers_one_killed(tmp_path):
    p0 = [3.7, 3.75, 3.8, 3.85, 3.9, 3.95]
    points = [{"p0": p, "seed": 1} for p in p0]
    references = [direct(p) for p in points]
    spec = vertex_spec(tmp_path / "s.toml", p0, [1])
    root = tmp_path / "store"
    file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        proc = subprocess.Popen([str(BIN / "dask"), *args], start_new_session=True, env=env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(proc)
        return proc

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(file))
        wait_for(file.exists, 60, "the scheduler")
        time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = [start("worker", address, "--nthreads", "1", "--no-dashboard", "--host",
                         "127.0.0.1", "--no-nanny", "--death-timeout", "60")
                   for _ in range(2)]
        driver = subprocess.Popen(
            [str(BIN / "rheoframe"), "sweep", "run", str(spec), "--store", str(root),
             "--scheduler", address, "--checkpoint-interval", "0.05", "--quiet"],
            start_new_session=True, env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        procs.append(driver)

        def victim() -> int | None:
            if not ((root / "results").is_dir() and partial_task(root)):
                return None
            done = {p.stem for p in (root / "results").glob("*.npz")}
            for marker in (root / "running").glob("*.json"):
                key = marker.stem
                if key not in done and any((root / "checkpoints").glob(f"{key}.*.npz")):
                    try:
                        return json.loads(marker.read_text())["pid"]
                    except (OSError, ValueError, KeyError):
                        return None
            return None

        wait_for(lambda: victim() is not None, 120, "a worker with a checkpointed task")
        pid = victim()
        assert pid in {w.pid for w in workers}
        os.kill(pid, signal.SIGKILL)
        killed = next(w for w in workers if w.pid == pid)
        killed.wait(timeout=30)
        out, _ = driver.communicate(timeout=300)
        assert driver.returncode == 0, out.decode()[-2000:]
    finally:
        stop(procs)
    store = rs.open(root)
    assert store.status()["done"] == len(p0)
    resumed = [r.info["resumed_from"] for _, r in store.results()]
    assert any(r is not None for r in resumed)      # the killed task continued elsewhere
    for (_, stored), reference in zip(store.results(), references, strict=True):
        assert_bitwise(stored, reference)
