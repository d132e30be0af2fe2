"""Checkpoints: validation on load, NaN/inf detection, resume semantics (issue 8 item 9)."""

import json
import zipfile

import numpy as np
import pytest

from rheoframe.flow import Flow
from rheoframe.models.vertex import VertexModel
from rheoframe.models.vertex import run as run_module
from rheoframe.models.vertex.checkpoint import CheckpointError, load_checkpoint
from rheoframe.models.vertex.dynamics import NonFiniteStateError
from rheoframe.protocols import Startup

FLOW = Flow.simple_shear(0.2)
TIMES = np.linspace(0, 10, 11)


@pytest.fixture(scope="module")
def model():
    return VertexModel(3.9, n_cells=16, seed=2)


@pytest.fixture(scope="module")
def full(model):
    return model.respond(FLOW, TIMES)


@pytest.fixture
def good(model, tmp_path):
    path = tmp_path / "run.npz"
    model.respond(FLOW, TIMES[:4], checkpoint=path)
    return path


def rewrite(src, dst, **changes):
    """Copy checkpoint ``src`` to ``dst`` with some arrays replaced (key -> array)."""
    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)
    return dst


def header_of(path):
    with np.load(path) as data:
        return json.loads(bytes(data["header"]).decode())


def test_a_good_checkpoint_loads(good):
    tissue, time, records, header = load_checkpoint(good)
    assert time == pytest.approx(TIMES[3]) and header["counters"][2] == 4
    assert records["stress"].shape == (4, 2, 2)


@pytest.mark.parametrize(
    "key, damage, what",
    [
        ("tissue/cell_vertices", lambda a: a[:-3], "shape"),
        ("tissue/vertex_neighbors", lambda a: a.ravel()[:-5], "shape"),
        ("tissue/positions", lambda a: np.where(np.arange(a.size).reshape(a.shape) == 7, np.nan, a),
         "non-finite"),
        ("tissue/vertex_neighbors", lambda a: a + 10**9, "out of range"),
        ("tissue/cell_vertices", lambda a: np.where(a >= 0, 3, a), "topology"),
        ("tissue/cell_sides", lambda a: a * 0 + 1, "side counts"),
        ("tissue/box", lambda a: -a, "box"),
        ("scalars", lambda a: np.array([np.inf, 1.0]), "time"),
        ("record/stress", lambda a: a[:2], "record stress"),
        ("tissue/cell_types", lambda a: a.astype(float), "int64"),
    ],
)  # fmt: skip
def test_damaged_arrays_are_refused_naming_the_file(good, tmp_path, key, damage, what):
    with np.load(good) as data:
        bad = damage(data[key])
    path = rewrite(good, tmp_path / "bad.npz", **{key: bad})
    with pytest.raises(CheckpointError, match=what) as err:
        load_checkpoint(path)
    assert str(path) in str(err.value)


def test_header_inconsistent_with_arrays(good, tmp_path):
    header = header_of(good)
    header["parameters"]["n_cells"] = 32
    blob = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with pytest.raises(CheckpointError, match="cell count"):
        load_checkpoint(rewrite(good, tmp_path / "h.npz", header=blob))
    header = header_of(good)
    header["counters"] = [0, 0, 99]
    blob = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with pytest.raises(CheckpointError, match="row count"):
        load_checkpoint(rewrite(good, tmp_path / "c.npz", header=blob))


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04garbage", bytes(range(256)) * 4, "half"])
def test_unreadable_files_name_the_file_and_never_suggest_pickle(good, tmp_path, content):
    path = tmp_path / "broken.npz"
    data = good.read_bytes()
    path.write_bytes(data[: len(data) // 2] if content == "half" else content)
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(path)
    assert str(path) in str(err.value) and "pickle" not in str(err.value)


def test_foreign_npz_and_missing_file(tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.arange(3))
    with pytest.raises(CheckpointError, match="foreign.npz"):
        load_checkpoint(foreign)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nothing.npz")
    assert zipfile.is_zipfile(foreign)


def test_resume_refuses_a_damaged_checkpoint(model, good, tmp_path):
    with np.load(good) as data:
        pos = data["tissue/positions"].copy()
    pos[3, 1] = np.nan
    path = rewrite(good, tmp_path / "nan.npz", **{"tissue/positions": pos})
    with pytest.raises(CheckpointError, match="nan.npz"):
        model.respond(FLOW, TIMES, checkpoint=path, resume=True)


def test_first_checkpoint_as_soon_as_the_rest_state_exists(model, tmp_path):
    path = tmp_path / "first.npz"
    seen = []

    def look(index, record):
        if index == 0:
            seen.append(load_checkpoint(path))

    model.respond(FLOW, TIMES[:3], checkpoint=path, checkpoint_interval=1e9, callback=look)
    tissue, time, records, header = seen[0]
    assert time == 0.0 and header["counters"] == [0, 0, 0] and records == {}
    np.testing.assert_array_equal(tissue.positions, model.rest_state()[0].positions)


def test_resume_is_bit_for_bit_from_a_mid_chunk_checkpoint(model, full, tmp_path, monkeypatch):
    """A checkpoint taken between outputs (every chunk) resumes to the uninterrupted run."""
    path = tmp_path / "mid.npz"
    copy = tmp_path / "copy.npz"
    save = run_module.save_checkpoint

    def save_and_keep_one(target, tissue, time, records, header):
        out = save(target, tissue, time, records, header)
        if TIMES[5] < time < TIMES[6] and not copy.exists():
            copy.write_bytes(target.read_bytes())
        return out

    monkeypatch.setattr(run_module, "save_checkpoint", save_and_keep_one)
    monkeypatch.setattr(run_module.run_shear, "__kwdefaults__",
                        dict(run_module.run_shear.__kwdefaults__, chunk_steps=7))  # fmt: skip
    model.respond(FLOW, TIMES, checkpoint=path, checkpoint_interval=0.0)
    _, time, _, header = load_checkpoint(copy)
    assert header["counters"][2] == 6 and TIMES[5] < time < TIMES[6]  # between outputs
    fresh = VertexModel(3.9, n_cells=16, seed=2)  # resume must not rebuild the rest state
    monkeypatch.setattr(fresh, "rest_state", lambda: pytest.fail("rest state rebuilt"))
    resumed = fresh.respond(FLOW, TIMES, checkpoint=copy, resume=True)
    assert resumed.info["resumed_from"] == 6
    np.testing.assert_array_equal(resumed.stress, full.stress)
    for name in full.fields:
        np.testing.assert_array_equal(resumed[name], full[name])


def test_resume_through_the_protocol_keywords(model, tmp_path):
    protocol = Startup(rate=0.2, strain=2.0, n=5)
    path = tmp_path / "p.npz"
    whole = protocol.run(model)
    protocol.run(model, checkpoint=path, checkpoint_interval=0.0, resume=True)  # fresh start
    again = protocol.run(model, checkpoint=path, checkpoint_interval=60.0, resume=True)
    assert again.info["resumed_from"] == 5
    np.testing.assert_array_equal(again.stress, whole.stress)


def test_resume_needs_a_checkpoint_and_a_missing_file_starts_afresh(model, full, tmp_path):
    with pytest.raises(ValueError, match="resume=True needs checkpoint"):
        model.respond(FLOW, TIMES, resume=True)
    r = model.respond(FLOW, TIMES, checkpoint=tmp_path / "new.npz", resume=True)
    assert r.info["resumed_from"] is None
    np.testing.assert_array_equal(r.stress, full.stress)


def test_unwritable_checkpoint_fails_before_the_run(tmp_path):
    fresh = VertexModel(3.9, n_cells=16, seed=2)
    with pytest.raises(CheckpointError, match="cannot be written"):
        fresh.respond(FLOW, TIMES, checkpoint=tmp_path / "missing" / "run.npz")
    with pytest.raises(CheckpointError, match="directory"):
        fresh.respond(FLOW, TIMES, checkpoint=tmp_path)
    assert fresh._rest is None  # nothing was simulated


@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0])
def test_bad_times_and_interval(model, bad):
    with pytest.raises(ValueError, match="times"):
        model.respond(FLOW, [0.0, bad] if bad != -1.0 else [bad, 1.0])
    with pytest.raises(ValueError, match="checkpoint_interval"):
        model.respond(FLOW, TIMES, checkpoint_interval=bad)


def test_nan_stops_the_run_naming_time_and_strain_and_keeps_the_checkpoint(
    model, tmp_path, monkeypatch
):
    path = tmp_path / "nan.npz"
    calls = {"n": 0}
    advance = run_module.advance

    def poisoned(system, time, *args):
        calls["n"] += 1
        if calls["n"] == 4:
            system.tissue.positions[5, 0] = np.nan
        return advance(system, time, *args)

    monkeypatch.setattr(run_module, "advance", poisoned)
    with pytest.raises(NonFiniteStateError, match=r"t = .*strain .*nan.npz is kept"):
        model.respond(FLOW, TIMES, checkpoint=path, checkpoint_interval=0.0)
    tissue, time, records, _ = load_checkpoint(path)  # the last good state, valid
    assert np.all(np.isfinite(tissue.positions)) and np.all(np.isfinite(records["stress"]))


def test_inf_in_the_last_step_is_caught_at_the_output(model, monkeypatch):
    advance = run_module.advance

    def poisoned(system, time, t_end, *args):
        out = advance(system, time, t_end, *args)
        if t_end >= TIMES[2]:
            system.tissue.positions[0, 1] = np.inf
        return out

    monkeypatch.setattr(run_module, "advance", poisoned)
    with pytest.raises(NonFiniteStateError, match=r"non-finite .* at t = 2 \(strain 0.4"):
        model.respond(FLOW, TIMES)
