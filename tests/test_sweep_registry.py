"""Materials declare what a sweep needs: the material registry (names, lazy plug-in import,
registration rules) and the checkpoint capability (which ``respond`` calls get which
checkpoint options)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rheoframe as rf
import rheoframe.sweep as rs
from rheoframe.material import Capabilities, Material, SteadyState
from rheoframe.sweep import registry
from rheoframe.sweep.store import Store
from rheoframe.sweep.task import checkpointing, execute

STARTUP = {"name": "Startup", "rate": 0.5, "strain": 1.0, "n": 5}


@pytest.fixture
def fresh_registry(monkeypatch):
    """The built-in registrations only (not what earlier code in this process registered,
    e.g. a tutorial's material), restored after the test (registrations stay local)."""
    monkeypatch.setattr(registry, "_REGISTRY", {
        name: cls for name, cls in registry.material_registry().items()
        if cls.__module__.startswith("rheoframe.")})


class Newtonian(Material):
    """``S = 2 eta D``; with ``checkpoint=True`` it declares the checkpoint capability and
    records every ``respond`` call's options in ``CALLS``.  ``steady_state`` measures from a
    run, as the vertex model does."""

    CALLS: list[dict] = []

    def __init__(self, viscosity: float = 1.0, checkpoint: bool = False):
        if not viscosity > 0:
            raise ValueError(f"viscosity = {viscosity!r} must be > 0")
        self.viscosity, self.checkpoint = viscosity, checkpoint
        self.capabilities = Capabilities(checkpoint=checkpoint)

    @property
    def parameters(self) -> dict:
        return {"viscosity": self.viscosity, "checkpoint": self.checkpoint}

    def respond(self, flow, times, **options):
        type(self).CALLS.append(dict(options, rate=flow.rate))
        times = np.asarray(times, dtype=float)
        stress = np.broadcast_to(2 * self.viscosity * flow.rate_of_strain(), (times.size, 2, 2))
        return rf.Response(stress=stress.copy(), fields={}, parameters=self.parameters,
                           model="Newtonian", flow=flow.to_dict(), time=times,
                           strain=flow.strain(times))

    def steady_state(self, flow, **options):
        run = self.respond(flow, np.array([0.0, 1.0]), **options)
        return SteadyState(stress=run.stress[-1], fields={})


@pytest.fixture
def calls():
    Newtonian.CALLS.clear()
    yield Newtonian.CALLS
    Newtonian.CALLS.clear()


# --- the registry -------------------------------------------------------------------------------

def test_the_plug_ins_register_their_materials():
    from rheoframe.models.vertex import VertexModel

    known = rs.material_registry()
    assert {name: known[name] for name in ("Maxwell", "FluidityMaxwell", "TissueModel",
                                            "VertexModel")} == {
        "Maxwell": rf.models.Maxwell, "FluidityMaxwell": rf.models.FluidityMaxwell,
        "TissueModel": rf.models.TissueModel, "VertexModel": VertexModel}
    assert rs.get_material("VertexModel") is VertexModel


def test_a_look_up_imports_only_the_plug_ins_it_needs():
    """In a fresh process: importing the sweep imports no plug-in, naming a continuum model
    imports ``rheoframe.models`` but not the vertex model, naming the vertex model imports it,
    and a plug-in that registers imports none of the sweep machinery."""
    code = (
        "import sys\n"
        "import rheoframe.sweep as rs\n"
        "loaded = lambda: sorted(m for m in ('rheoframe.models', 'rheoframe.models.vertex',"
        " 'rheoframe.sweep.spec') if m in sys.modules)\n"
        "print(loaded())\n"
        "rs.get_material('Maxwell'); print(loaded())\n"
        "rs.resolve_material('VertexModel'); print(loaded())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split("\n")
    assert out[:3] == ["[]", "['rheoframe.models']",
                       "['rheoframe.models', 'rheoframe.models.vertex', 'rheoframe.sweep.spec']"]
    bare = ("import sys, rheoframe.models\n"
            "print(sorted(m for m in sys.modules if m.startswith('rheoframe.sweep')))")
    out = subprocess.run([sys.executable, "-c", bare], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "['rheoframe.sweep', 'rheoframe.sweep.registry']"


def test_an_unknown_name_lists_every_registered_one():
    builtin = ("FluidityMaxwell", "Maxwell", "TissueModel", "VertexModel")
    with pytest.raises(ValueError, match=r"^unknown material 'Nope'; materials are \[") as info:
        rs.get_material("Nope")
    assert all(repr(name) in str(info.value) for name in builtin)
    with pytest.raises(ValueError, match=r"^material model = 'Nope' must be one of \[.*\] or "
                                         r"'package.module:Class'$") as info:
        rs.resolve_material("Nope")
    assert all(repr(name) in str(info.value) for name in builtin)


def test_registration_rules(fresh_registry):
    assert rs.register_material(Newtonian) is Newtonian                 # a decorator
    assert rs.get_material("Newtonian") is Newtonian
    assert rs.register_material(Newtonian, "Water") is Newtonian
    assert rs.get_material("Water") is Newtonian
    rs.register_material(Newtonian)                                     # again: no error

    class Newtonian2(Newtonian):
        pass

    with pytest.raises(ValueError, match=r"'Maxwell' is taken by rheoframe.models.maxwell:"
                                         r"Maxwell; register test_sweep_registry:"
                                         r".*Newtonian2 under another name"):
        rs.register_material(Newtonian2, "Maxwell")
    assert rs.get_material("Maxwell") is rf.models.Maxwell               # the refusal kept it
    with pytest.raises(ValueError, match="must be a Python identifier"):
        rs.register_material(Newtonian, "mine:Newtonian")
    with pytest.raises(ValueError, match="must be a Python identifier"):
        rs.register_material(Newtonian, "")
    with pytest.raises(TypeError, match="needs a class"):
        rs.register_material(Newtonian(), "water")


def test_a_class_registered_again_replaces_its_entry(fresh_registry):
    """A notebook cell run again defines a new class at the same path: it takes the name."""
    first = type("Redefined", (Newtonian,), {"__module__": "notebook"})
    second = type("Redefined", (Newtonian,), {"__module__": "notebook"})
    rs.register_material(first)
    rs.register_material(second)
    assert rs.get_material("Redefined") is second
    assert rs.resolve_material("notebook:Redefined") is second          # nothing to import


def test_a_registered_class_is_swept_by_name_without_being_importable(tmp_path, fresh_registry,
                                                                       calls):
    """A material defined where workers cannot import it (a function body here, a script or
    notebook cell in use) runs in-process: its tasks name it by path, found in the registry."""

    @rs.register_material
    class Local(Newtonian):
        pass

    sweep = rs.Sweep("Local", grid={"viscosity": [1.0, 3.0]}, protocol=STARTUP)
    tasks = sweep.validate()
    assert tasks[0].model.endswith(":test_a_registered_class_is_swept_by_name_without_being_"
                                   "importable.<locals>.Local")
    store = Store.prepare(tmp_path / "s", sweep)
    assert [execute(t, str(store.root))["status"] for t in tasks] == ["done", "done"]
    for point, result in store.results():
        assert np.allclose(result.shear_stress, point["viscosity"] * STARTUP["rate"],
                           rtol=1e-15)


# --- the checkpoint capability ------------------------------------------------------------------

def test_who_declares_the_checkpoint_capability():
    from rheoframe.models.vertex import VertexModel

    assert Capabilities().checkpoint is False
    assert VertexModel.capabilities.checkpoint is True
    for name in ("Maxwell", "FluidityMaxwell", "TissueModel"):
        assert rs.get_material(name).capabilities.checkpoint is False, name


def test_every_respond_call_of_a_checkpointing_material_gets_its_own_file(tmp_path, calls):
    """A flow curve of two rates: two ``respond`` calls, from inside ``steady_state`` (the
    material's own method), numbered in order; the material keeps its class."""
    protocol = {"name": "FlowCurve", "rates": [1.0, 2.0]}
    sweep = rs.Sweep("test_sweep_registry:Newtonian", settings={"checkpoint": True},
                     protocol=protocol)
    (task,) = sweep.tasks()
    store = Store.prepare(tmp_path / "s", sweep)
    assert execute(task, str(store.root), checkpoint_interval=7.0)["status"] == "done"
    assert [c["rate"] for c in calls] == [1.0, 2.0]
    assert [c["checkpoint"] for c in calls] == [store.checkpoint_path(task.key, i)
                                                for i in (0, 1)]
    assert all(c["resume"] is True and c["checkpoint_interval"] == 7.0
               and callable(c["callback"]) for c in calls)
    ((_, stored),) = store.results()
    direct = rf.protocols.FlowCurve(rates=[1.0, 2.0]).run(Newtonian(checkpoint=True))
    assert np.array_equal(stored.stress, direct.stress)


class Beating(Newtonian):
    """Calls ``callback(index, record)`` after each output, as the vertex model does."""

    def respond(self, flow, times, **options):
        for index in range(len(times)):
            options["callback"](index, {})
        return super().respond(flow, times, **options)


def test_the_heartbeat_names_the_call_and_its_last_output(tmp_path, calls):
    sweep = rs.Sweep("test_sweep_registry:Beating", settings={"checkpoint": True},
                     protocol=STARTUP)
    (task,) = sweep.tasks()
    store = Store.prepare(tmp_path / "s", sweep)
    material = checkpointing(task.build_material(), store, task, 1.0)
    assert type(material) is Beating
    progress = []
    for n in (3, 4):
        material.respond(rf.Flow.simple_shear(1.0), np.linspace(0.0, 1.0, n))
        marker = store.running()[task.key]
        progress.append((marker["call"], marker["outputs"], marker["of"]))
    assert progress == [(0, 3, 3), (1, 4, 4)]


def test_options_the_protocol_gives_win(tmp_path, calls):
    protocol = {"name": "FlowCurve", "rates": [1.0], "options": {"resume": False}}
    sweep = rs.Sweep("test_sweep_registry:Newtonian", settings={"checkpoint": True},
                     protocol=protocol)
    (task,) = sweep.tasks()
    store = Store.prepare(tmp_path / "s", sweep)
    assert execute(task, str(store.root))["status"] == "done"
    assert calls[0]["resume"] is False and calls[0]["checkpoint"] == store.checkpoint_path(
        task.key, 0)


def test_a_material_without_the_capability_gets_no_checkpoint_options(tmp_path, calls):
    sweep = rs.Sweep("test_sweep_registry:Newtonian", protocol=STARTUP)
    (task,) = sweep.tasks()
    store = Store.prepare(tmp_path / "s", sweep)
    assert execute(task, str(store.root))["status"] == "done"
    assert [set(c) for c in calls] == [{"rate"}]
    with pytest.raises(TypeError, match="Newtonian does not declare capabilities.checkpoint"):
        checkpointing(task.build_material(), store, task, 1.0)
    assert not any(Path(store.root, "checkpoints").iterdir())


def test_a_class_that_is_no_material_fails_with_the_protocols_error(tmp_path):
    sweep = rs.Sweep("collections:OrderedDict", protocol=STARTUP)
    (task,) = sweep.validate()
    store = Store.prepare(tmp_path / "s", sweep)
    outcome = execute(task, str(store.root))
    assert outcome["status"] == "failed"
    assert outcome["error"].startswith("TypeError: Startup.run: material must be a rheoframe "
                                       "Material"), outcome["error"]
