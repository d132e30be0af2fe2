"""The code cache cannot go stale: keys over everything the generated code depends on,
atomic writes under concurrent processes, damaged entries regenerated, a bounded size."""

import importlib.util
import os
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

import rheoframe as rf
from rheoframe import cache
from rheoframe.cache import eviction, keys
from rheoframe.constitutive import codegen
from rheoframe.models import Maxwell

ROOT = Path(__file__).resolve().parents[1]

# A user's model script: x' = GAIN * rate - x / tau from rest, shear stress x.  Exactly
# x(t) = GAIN * rate * tau * (1 - exp(-t / tau)).
HEADER = """\
import numpy as np
import rheoframe as rf
from rheoframe.constitutive.fields import Parameter, Scalar
from rheoframe.constitutive.model import ConstitutiveModel
"""
MODEL = """
class Relax(ConstitutiveModel):
    x = Scalar("elastic strain x, dimensionless")
    tau = Parameter(0.5, "relaxation time tau, time", lower=0.0)

    @staticmethod
    def evolution(state, par, kin):
        return {"x": DRIVE - state.x / par.tau}

    @staticmethod
    def stress(state, par):
        return [[0, state.x], [state.x, 0]]

    def rest_state(self):
        return {"x": 0.0}
"""
RUN = """
if __name__ == "__main__":
    r = Relax().respond(rf.Flow.simple_shear(RATE), TIMES)
    print(repr(r.shear_stress.tolist()))
"""
RATE, TAU = 0.2, 0.5
TIMES = [0.0, 0.3, 1.0, 2.5]

# Ways a user's model reaches a constant, {K}: each a set of files (the model in model.py).
VARIANTS = {
    "helper and constant in the script": {
        "model.py": HEADER + "GAIN = {K}\n\ndef drive(rate):\n    return GAIN * rate\n"
        + MODEL.replace("DRIVE", "drive(kin.rate)")},
    "helper imported from the user's module": {
        "helpers.py": "GAIN = {K}\n\ndef drive(rate):\n    return GAIN * rate\n",
        "model.py": HEADER + "from helpers import drive\n" + MODEL.replace("DRIVE",
                                                                          "drive(kin.rate)")},
    "module attribute": {
        "helpers.py": "GAIN = {K}\n\ndef drive(rate):\n    return GAIN * rate\n",
        "model.py": HEADER + "import helpers\n" + MODEL.replace("DRIVE",
                                                                "helpers.drive(kin.rate)")},
    "constant two modules away": {
        "constants.py": "GAIN = {K}\n",
        "helpers.py": "from constants import GAIN\n\ndef drive(rate):\n    return GAIN * rate\n",
        "model.py": HEADER + "from helpers import drive\n" + MODEL.replace("DRIVE",
                                                                          "drive(kin.rate)")},
    "constant as a module's attribute": {
        "constants.py": "GAIN = {K}\n",
        "helpers.py": "import constants\n\ndef drive(rate):\n    return constants.GAIN * rate\n",
        "model.py": HEADER + "from helpers import drive\n" + MODEL.replace("DRIVE",
                                                                          "drive(kin.rate)")},
    "helper calling a helper": {
        "model.py": HEADER + "GAIN = {K}\n\ndef gain():\n    return GAIN\n\n"
        "def drive(rate):\n    return gain() * rate\n" + MODEL.replace("DRIVE",
                                                                       "drive(kin.rate)")},
    "closure value": {
        "model.py": HEADER + "def make(g):\n    return lambda rate: g * rate\n\n"
        "drive = make({K})\n" + MODEL.replace("DRIVE", "drive(kin.rate)")},
    "default argument": {
        "model.py": HEADER + "def drive(rate, gain={K}):\n    return gain * rate\n"
        + MODEL.replace("DRIVE", "drive(kin.rate)")},
    "literal in the law": {"model.py": HEADER + MODEL.replace("DRIVE", "{K} * kin.rate")},
    "class attribute": {
        "model.py": HEADER + MODEL.replace("DRIVE", "Relax.gain * kin.rate").replace(
            "    @staticmethod\n    def evolution", "    gain = {K}\n\n    @staticmethod\n"
            "    def evolution", 1)},
    "numpy array": {
        "model.py": HEADER + "WEIGHTS = np.array([{K}, 1.0])\n"
        + MODEL.replace("DRIVE", "float(WEIGHTS[0]) * kin.rate")},
    "dict": {
        "model.py": HEADER + "SETTINGS = dict(gain={K})\n"
        + MODEL.replace("DRIVE", "SETTINGS['gain'] * kin.rate")},
    "dataclass instance": {
        "model.py": HEADER + "from dataclasses import dataclass\n\n@dataclass(frozen=True)\n"
        "class Config:\n    gain: float\n\nCONFIG = Config({K})\n"
        + MODEL.replace("DRIVE", "CONFIG.gain * kin.rate")},
    "plain object": {
        "model.py": HEADER + "class Holder:\n    def __init__(self, g):\n        self.g = g\n\n"
        "HOLDER = Holder({K})\n" + MODEL.replace("DRIVE", "HOLDER.g * kin.rate")},
    "sympy expression": {
        "model.py": HEADER + "import sympy as sp\nGAIN = sp.Rational({K}, 7)\n"
        + MODEL.replace("DRIVE", "GAIN * kin.rate")},
}
USER_MODULES = ("model", "helpers", "constants")


def _write(directory: Path, files: dict, gain: int, run: bool = False) -> None:
    for name, text in files.items():
        text = text.replace("{K}", str(gain))
        if run and name == "model.py":
            text += f"RATE, TIMES = {RATE}, {TIMES}\n" + RUN
        (directory / name).write_text(text)


def _import_model(directory: Path) -> type:
    """Import the user's model afresh, as a new process would."""
    for name in USER_MODULES:
        sys.modules.pop(name, None)
    spec = importlib.util.spec_from_file_location("model", directory / "model.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["model"] = module
    spec.loader.exec_module(module)
    return module.Relax


@pytest.fixture
def user_dir(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in USER_MODULES:
        sys.modules.pop(name, None)


def _key(model_cls) -> str:
    return cache.key(model_cls, "test", rf.Flow.simple_shear(1.0).shape)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_key_follows_every_value_the_model_reaches(variant, user_dir):
    files = VARIANTS[variant]
    keys = []
    for gain in (2, 3, 2):
        _write(user_dir, files, gain)
        keys.append(_key(_import_model(user_dir)))
    assert keys[0] != keys[1], "an edited constant must change the key"
    assert keys[0] == keys[2], "the same code must give the same key (cache hits)"


def test_key_follows_a_notebook_cell():
    """Code with no file (a notebook's __main__, exec'd cells): edited cells, new keys."""
    def cell(gain):
        namespace = {"__name__": "__main__"}
        exec(compile(HEADER + f"GAIN = {gain}\n\ndef drive(rate):\n    return GAIN * rate\n"
                     + MODEL.replace("DRIVE", "drive(kin.rate)"), "<cell>", "exec"),
             namespace)
        return namespace["Relax"]

    assert _key(cell(2)) != _key(cell(3))
    assert _key(cell(2)) == _key(cell(2))


def test_key_is_the_same_in_every_process(user_dir):
    """No hash seeds, addresses or import order in the key: processes share entries."""
    _write(user_dir, VARIANTS["constant two modules away"], 2)
    code = ("import sys; sys.path.insert(0, '.'); import rheoframe as rf, model; "
            "from rheoframe import cache; "
            "print(cache.key(model.Relax, 'test', rf.Flow.simple_shear(1.0).shape))")
    other = subprocess.run([sys.executable, "-c", code], cwd=user_dir, check=True, text=True,
                           capture_output=True, env={**os.environ, "PYTHONHASHSEED": "12345"})
    assert other.stdout.strip() == _key(_import_model(user_dir))


def test_the_generator_is_the_code_writers_and_what_they_import():
    generator = set(keys.source_modules(*keys.GENERATOR))
    assert {"rheoframe.constitutive.codegen", "rheoframe.constitutive.derive",
            "rheoframe.solvers.rosenbrock", "rheoframe.solvers.signatures",
            "rheoframe.constitutive.tensor", "rheoframe.constitutive.fields",
            "rheoframe.constitutive.unknowns"} <= generator
    tissue = set(keys.source_modules("rheoframe.models.tissue"))
    assert {"rheoframe.models.tissue", "rheoframe.models.fluidity", "rheoframe.constitutive.model",
            "rheoframe.constitutive.tensor"} <= tissue
    for modules in (generator, tissue):
        assert not [m for m in modules if m.startswith(("rheoframe.fit", "rheoframe.sweep",
                                                         "rheoframe.protocols",
                                                         "rheoframe.cache",
                                                         "rheoframe.apps.figures",
                                                         "rheoframe.apps.cli",
                                                         "rheoframe.models.vertex"))]
    assert "rheoframe.models.fluidity" not in keys.source_modules("rheoframe.models.maxwell")


def test_every_module_the_key_reads_has_a_source_file():
    """An import the search cannot resolve would be a module silently left out."""
    for root in (*keys.GENERATOR, "rheoframe.models.tissue", "rheoframe.constitutive.model"):
        for name in keys.source_modules(root):
            assert keys._source_file(name) is not None and keys._source_file(name).is_file()


def _edited(monkeypatch, module: str, edit):
    """Read module ``module``'s file as ``edit(text)`` from now on, as a new process would."""
    target = keys._source_file(module)
    read = keys._read_source.__wrapped__

    def source(path):
        return edit(read(path)) if path == target else read(path)

    monkeypatch.setattr(keys, "_read_source", source)
    for memo in (keys.source_digest, keys.environment_digest, keys.module_digest):
        memo.cache_clear()


def _clear_source_memos():
    for memo in (keys._read_source, keys.source_digest, keys.environment_digest,
                 keys.module_digest):
        memo.cache_clear()


@pytest.mark.parametrize(("module", "tissue", "maxwell"), [
    ("rheoframe.constitutive.tensor", True, True),  # derive's tensor algebra, tissue helpers
    ("rheoframe.models.fluidity", True, False),     # a helper only the tissue model calls
    ("rheoframe.solvers.rosenbrock", True, True),   # the solver template
    ("rheoframe.constitutive.codegen", True, True),
    ("rheoframe.constitutive.model", True, True),                # the base class
    ("rheoframe.fit.grid", False, False),           # no generated code depends on these
    ("rheoframe.protocols.startup", False, False),
    ("rheoframe.sweep.task", False, False),
    ("rheoframe.cache.store", False, False),
    ("rheoframe.solving.step", True, True),         # the base class's drivers reach it
    ("rheoframe.solving.sensitivity", False, False),  # keyed by its own entries only
])
def test_key_follows_the_source_the_code_depends_on_only(module, tissue, maxwell, monkeypatch):
    import importlib

    import rheoframe.models

    importlib.import_module(module)
    models = (rheoframe.models.TissueModel, Maxwell)
    before = [_key(m) for m in models]
    try:
        _edited(monkeypatch, module, lambda text: b'"""An edited docstring."""\n' + text)
        after = [_key(m) for m in models]
    finally:
        monkeypatch.undo()
        _clear_source_memos()
    assert [a != b for a, b in zip(after, before, strict=True)] == [tissue, maxwell]
    assert [_key(m) for m in models] == before


@pytest.mark.parametrize("module", ["rheoframe.solving.step", "rheoframe.solving.sensitivity"])
def test_a_generator_outside_the_generator_list_keys_its_own_source(module, monkeypatch):
    """The instantaneous-step limit and the sensitivity system print code of their own: an
    edit to their module gives their entries new keys (the step's through the model's source
    closure, the sensitivity system's through its own module digest; above, an edit to the
    sensitivity module leaves the models' keys)."""
    import importlib

    from rheoframe.models import TissueModel
    from rheoframe.solving import sensitivity, step

    importlib.import_module(module)
    seen = []

    def record(name, key, source):
        seen.append(key)
        raise LookupError("recorded")           # stop before any sympy work

    def compile_once():
        if module.endswith("step"):
            monkeypatch.setattr(step, "cached_module", record)
            step.STEP_SYSTEMS.clear()
            call = lambda: step.step_system(TissueModel)  # noqa: E731
        else:
            monkeypatch.setattr(sensitivity.cache, "cached_module", record)
            sensitivity.SENSITIVITY_SYSTEMS.clear()
            call = lambda: sensitivity.sensitivity_system(  # noqa: E731
                TissueModel, rf.Flow.simple_shear(1.0), wrt=("alpha",))
        with pytest.raises(LookupError, match="recorded"):
            call()

    try:
        compile_once()
        _edited(monkeypatch, module, lambda text: b'"""An edited docstring."""\n' + text)
        compile_once()
    finally:
        monkeypatch.undo()
        _clear_source_memos()
        step.STEP_SYSTEMS.clear()
        sensitivity.SENSITIVITY_SYSTEMS.clear()
    assert len(seen) == 2 and seen[0] != seen[1]


FRESH = """
import importlib.util, os, sys, tomllib
root = sys.argv[1]
with open(os.path.join(root, "pyproject.toml"), "rb") as fh:
    dirs = tomllib.load(fh)["tool"]["setuptools"]["package-dir"]

class TreeFinder:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name not in dirs:
            return None
        where = os.path.join(root, dirs[name])
        return importlib.util.spec_from_file_location(
            name, os.path.join(where, "__init__.py"), submodule_search_locations=[where])

sys.meta_path.insert(0, TreeFinder)
import rheoframe as rf
from rheoframe import cache
assert rf.__file__.startswith(root), rf.__file__
print(cache.key(rf.models.TissueModel, "test", rf.Flow.simple_shear(1.0).shape))
"""


def test_a_new_process_sees_an_edited_helper_and_ignores_an_unrelated_edit(tmp_path):
    """On a copy of the source tree, in fresh processes: a comment added to the tissue
    model's helper module changes the key; a docstring edited in fit/ does not."""
    import shutil

    tree = tmp_path / "tree"
    for folder in ("rheoframe", "models", "protocols"):
        shutil.copytree(ROOT / folder, tree / folder,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")

    def fresh_key() -> str:
        out = subprocess.run([sys.executable, "-c", FRESH, str(tree)], text=True,
                             capture_output=True, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        return out.stdout.strip()

    def prepend(relative: str, text: str) -> None:
        path = tree / relative
        path.write_text(text + path.read_text())

    original = fresh_key()
    assert original == _key(rf.models.TissueModel)
    prepend("rheoframe/fit/grid.py", '"""An edited docstring."""\n')
    assert fresh_key() == original
    prepend("models/fluidity.py", "# an edited helper module\n")
    assert fresh_key() != original


@pytest.mark.parametrize("change", ["version", "library"])
def test_key_follows_the_environment(change, monkeypatch):
    before = _key(Maxwell)
    try:
        if change == "version":
            monkeypatch.setattr(keys, "__version__", "999.0")
        else:
            monkeypatch.setattr(keys, "_library_version",
                                lambda top: "0.0" if top == "numba" else "1.0")
        keys.environment_digest.cache_clear()
        assert _key(Maxwell) != before
    finally:
        monkeypatch.undo()
        keys.environment_digest.cache_clear()
    assert _key(Maxwell) == before


def test_bindings_notice_a_rebound_helper_not_an_unrelated_name(user_dir):
    _write(user_dir, VARIANTS["helper and constant in the script"], 2)
    model = _import_model(user_dir)
    key, bindings = cache.keyed(model, "test")
    assert key == cache.key(model, "test") and bindings.unchanged()
    namespace = sys.modules["model"].__dict__
    namespace["UNRELATED"] = 1
    assert bindings.unchanged()
    namespace["GAIN"] = 3                         # e.g. the cell that sets it, run again
    assert not bindings.unchanged()


def test_bindings_notice_a_rebound_closure_value():
    def make(gain):
        def drive(rate):
            return gain * rate

        def set_gain(value):
            nonlocal gain
            gain = value
        return drive, set_gain

    drive, set_gain = make(2.0)
    fp = keys._Fingerprint()
    fp.feed(drive)
    bindings = keys.Bindings(tuple(fp.names), tuple(fp.cells))
    assert bindings.unchanged()
    set_gain(3.0)
    assert not bindings.unchanged()


def test_compiled_system_keys_on_the_flow_pattern(monkeypatch):
    """Flow pattern, clock, pruned set and waveform all enter the key."""
    seen = []

    class Stop(Exception):
        pass

    def capture(prefix, key, generate):
        seen.append(key)
        raise Stop

    monkeypatch.setattr(cache, "cached_module", capture)
    codegen._MEMO.clear()
    cases = [(rf.Flow.simple_shear(1.0), "strain", frozenset(), "constant"),
             (rf.Flow.planar_extension(1.0), "strain", frozenset(), "constant"),
             (rf.Flow.simple_shear(1.0), "time", frozenset(), "constant"),
             (rf.Flow.simple_shear(1.0), "time", frozenset(), "harmonic"),
             (rf.Flow.simple_shear(1.0), "strain", frozenset({"orientation_yy"}), "constant")]
    for flow, clock, zero, waveform in cases:
        with pytest.raises(Stop):
            codegen.compiled_system(Maxwell, flow, clock, zero, waveform)
    assert len(set(seen)) == len(cases)


def _fake_modules(monkeypatch) -> tuple[list, list]:
    """Record the keys computed and the entries asked for, without generating code."""
    computed, asked = [], []
    keyed = cache.keyed

    def counting(*args):
        result = keyed(*args)
        computed.append(result[0])
        return result

    def entry(prefix, key, generate):
        asked.append(key)
        return types.SimpleNamespace(VARIABLES=[], PRUNED=[], PARAMETERS=["rate"])

    monkeypatch.setattr(cache, "keyed", counting)
    monkeypatch.setattr(cache, "cached_module", entry)
    codegen._MEMO.clear()
    return computed, asked


def test_the_key_is_computed_once_per_class_and_flow_not_per_model(monkeypatch):
    computed, asked = _fake_modules(monkeypatch)
    flow = rf.Flow.simple_shear(1.0)
    state = {"orientation": np.zeros((2, 2))}
    from rheoframe.solving.bind import system_for

    first = system_for(Maxwell(modulus=3.0), flow, state)
    for k in range(5):
        assert system_for(Maxwell(modulus=1.0 + k), rf.Flow.simple_shear(2.0 + k),
                          state) is first
    assert len(computed) == len(asked) == 1
    system_for(Maxwell(), rf.Flow.planar_extension(1.0), state)
    assert len(computed) == len(asked) == 2
    codegen._MEMO.clear()


def test_a_helper_rebound_in_the_running_process_gives_a_new_key(user_dir, monkeypatch):
    computed, asked = _fake_modules(monkeypatch)
    _write(user_dir, VARIANTS["helper and constant in the script"], 2)
    model = _import_model(user_dir)
    flow = rf.Flow.simple_shear(1.0)
    first = codegen.compiled_system(model, flow)
    assert codegen.compiled_system(model, flow) is first and len(computed) == 1
    namespace = sys.modules["model"].__dict__
    namespace["GAIN"] = 3                         # the notebook cell that sets it, run again
    second = codegen.compiled_system(model, flow)
    assert second is not first and asked == [first.key, second.key]
    namespace["UNRELATED"] = 1
    assert codegen.compiled_system(model, flow) is second and len(computed) == 2
    drive = namespace["drive"]                    # rebound to an equal copy: the same key
    namespace["drive"] = types.FunctionType(drive.__code__, drive.__globals__, drive.__name__,
                                            drive.__defaults__, drive.__closure__)
    assert codegen.compiled_system(model, flow) is second
    assert computed == [first.key, second.key, second.key] and len(asked) == 2
    codegen._MEMO.clear()


# --- entries on disk ------------------------------------------------------------------------


@pytest.fixture
def cache_at(tmp_path, monkeypatch):
    directory = tmp_path / "cache"
    monkeypatch.setenv("RHEOFRAME_CACHE_DIR", str(directory))
    monkeypatch.delenv("RHEOFRAME_CACHE_MAX_MB", raising=False)
    yield directory
    for name in [n for n in sys.modules if n.startswith("rheoframe_generated_rf_t")]:
        del sys.modules[name]


def _generator(value, calls):
    def generate():
        calls.append(value)
        return f"VALUE = {value!r}\n"
    return generate


def test_cached_module_generates_once_then_loads(cache_at):
    calls = []
    module = cache.cached_module("rf_t", "a" * 24, _generator(1, calls))
    assert module.VALUE == 1 and calls == [1]
    del sys.modules[module.__name__]                 # a fresh process
    assert cache.cached_module("rf_t", "a" * 24, _generator(2, calls)).VALUE == 1
    assert calls == [1]
    assert [p.name for p in cache_at.glob("*.py")] == [f"rf_t_{'a' * 24}.py"]


@pytest.mark.parametrize("damage", ["truncated", "empty", "foreign", "binary"])
def test_a_damaged_entry_is_regenerated(damage, cache_at):
    calls = []
    module = cache.cached_module("rf_t", "b" * 24, _generator(1, calls))
    path = Path(module.__file__)
    del sys.modules[module.__name__]
    text = path.read_text()
    path.write_bytes({"truncated": text[: len(text) // 2].encode(), "empty": b"",
                      "foreign": b"VALUE = 666\n", "binary": os.urandom(300)}[damage])
    assert cache.cached_module("rf_t", "b" * 24, _generator(1, calls)).VALUE == 1
    assert calls == [1, 1]


def test_write_atomic_leaves_no_partial_file(tmp_path, monkeypatch):
    path = tmp_path / "rf_x.py"
    path.write_text("OLD = 1\n")

    def fail(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        cache.write_atomic(path, "NEW = 1\n" * 1000)
    assert path.read_text() == "OLD = 1\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rf_x.py"]


WORKER = """
import sys, time
from pathlib import Path
from rheoframe import cache

ready, log, n = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
(ready / sys.argv[4]).touch()
deadline = time.time() + 120
while len(list(ready.iterdir())) < n and time.time() < deadline:
    time.sleep(0.01)

def generate():
    with open(log, "a") as fh:
        fh.write("generated\\n")
    time.sleep(1.0)
    return "VALUE = 42\\n" + "# padding\\n" * 20000

print(cache.cached_module("rf_t", "c" * 24, generate).VALUE)
"""


def test_concurrent_processes_generate_once(cache_at, tmp_path):
    ready, log = tmp_path / "ready", tmp_path / "log"
    ready.mkdir()
    n = 3
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(ready), str(log), str(n),
                               str(i)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for i in range(n)]
    outs = [p.communicate(timeout=240) for p in procs]
    assert [p.returncode for p in procs] == [0] * n, [err for _, err in outs]
    assert [out.strip() for out, _ in outs] == ["42"] * n
    assert log.read_text().count("generated") == 1
    assert not list(cache_at.glob("*.tmp"))


def _fake_entry(directory: Path, stem: str, sizes: tuple, age: float) -> None:
    (directory / "__pycache__").mkdir(parents=True, exist_ok=True)
    paths = [directory / f"{stem}.py", directory / "__pycache__" / f"{stem}.f-1.py311.nbc"]
    for path, size in zip(paths, sizes, strict=True):
        path.write_bytes(b"x" * size)
        os.utime(path, (time.time() - age, time.time() - age))


def test_eviction_removes_least_recently_used_first(tmp_path):
    for stem, age in (("rf_a_1", 300), ("rf_b_2", 200), ("rf_c_3", 100), ("rf_d_4", 0)):
        _fake_entry(tmp_path, stem, (1000, 3000), age)
    (tmp_path / "notes.txt").write_text("not the cache's")
    old_tmp, new_tmp = tmp_path / "rf_.dead.tmp", tmp_path / "rf_.writing.tmp"
    for p, age in ((old_tmp, 2 * eviction._STALE_TMP_S), (new_tmp, 0)):
        p.write_text("partial")
        os.utime(p, (time.time() - age, time.time() - age))
    assert cache.evict(limit=8000, keep={"rf_a_1"}, directory=tmp_path) == 2
    assert [e.stem for e in cache.entries(tmp_path)] == ["rf_a_1", "rf_d_4"]
    assert (tmp_path / "notes.txt").exists() and new_tmp.exists() and not old_tmp.exists()
    assert cache.evict(limit=8000, directory=tmp_path) == 0


def test_size_is_bounded(cache_at, monkeypatch):
    monkeypatch.setenv("RHEOFRAME_CACHE_MAX_MB", "0.0045")     # room for two entries
    for k in "defg":
        cache.cached_module("rf_t", k * 24, lambda: "VALUE = 1\n" + "#" * 2000 + "\n")
        assert sum(e.size for e in cache.entries()) <= 4500 + 2100
        time.sleep(0.02)
    assert [e.stem for e in cache.entries()] == ["rf_t_" + "f" * 24, "rf_t_" + "g" * 24]


@pytest.mark.parametrize("text", ["abc", "0", "-5", "inf", "nan"])
def test_bad_size_bound_names_the_variable(text, monkeypatch):
    monkeypatch.setenv("RHEOFRAME_CACHE_MAX_MB", text)
    with pytest.raises(ValueError, match="RHEOFRAME_CACHE_MAX_MB"):
        cache.max_bytes()


def test_clear_removes_only_the_caches_files(tmp_path):
    _fake_entry(tmp_path, "rf_a_1", (10, 20), 0)
    (tmp_path / "keep.txt").write_text("mine")
    assert cache.clear(tmp_path) == (1, 30)
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["keep.txt"]


def test_the_test_session_has_its_own_cache():
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rheoframe"
    assert cache.cache_dir() != home


def test_cache_directory_fallbacks(monkeypatch, tmp_path):
    monkeypatch.delenv("RHEOFRAME_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.cache_dir() == tmp_path / "rheoframe"


# --- the scenario, end to end in fresh processes -------------------------------------


def _run_script(directory: Path, cache_dir: Path, jit: bool) -> list[float]:
    env = {**os.environ, "RHEOFRAME_CACHE_DIR": str(cache_dir)}
    if not jit:
        env["NUMBA_DISABLE_JIT"] = "1"        # same cache path, no compile time
    out = subprocess.run([sys.executable, "model.py"], cwd=directory, env=env, text=True,
                         capture_output=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return eval(out.stdout.strip().splitlines()[-1])


def _exact(gain: float) -> np.ndarray:
    return gain * RATE * TAU * (1 - np.exp(-np.asarray(TIMES) / TAU))


def _edit_between_runs(directory, cache_dir, variant, jit):
    results = []
    for gain in (2, 3, 2):
        _write(directory, VARIANTS[variant], gain, run=True)
        results.append(np.array(_run_script(directory, cache_dir, jit)))
        entries = sorted(p.name for p in cache_dir.glob("rf_relax_*.py"))
        scale = np.abs(_exact(gain)).max()
        np.testing.assert_allclose(results[-1], _exact(gain), rtol=1e-6, atol=1e-9 * scale)
    assert len(entries) == 2                   # the third run found the first one's code
    np.testing.assert_array_equal(results[0], results[2])


def test_edited_helper_constant_gives_the_new_result(tmp_path):
    """The issue's scenario: a script whose evolution calls a helper using a module-level
    constant; the constant is edited between two fresh-process runs against one cache (and
    a third run, with the first constant, finds the first run's code)."""
    _edit_between_runs(tmp_path, tmp_path / "cache", "helper and constant in the script",
                       jit=False)


@pytest.mark.slow
def test_edited_helper_constant_gives_the_new_result_compiled(tmp_path):
    """The same, compiled by numba, with the constant in a module the helper imports."""
    _edit_between_runs(tmp_path, tmp_path / "cache", "constant two modules away", jit=True)


@pytest.mark.slow
def test_concurrent_compiles_share_one_entry(tmp_path):
    """Several processes compiling one model at once against an empty cache (the sweep
    engine's workers): all get the exact answer, one entry is written, no temporary files."""
    _write(tmp_path, VARIANTS["helper and constant in the script"], 2, run=True)
    env = {**os.environ, "RHEOFRAME_CACHE_DIR": str(tmp_path / "cache")}
    procs = [subprocess.Popen([sys.executable, "model.py"], cwd=tmp_path, env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for _ in range(3)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [err for _, err in outs]
    for out, _ in outs:
        np.testing.assert_allclose(eval(out.strip().splitlines()[-1]), _exact(2), rtol=1e-6,
                                   atol=1e-9)
    assert len(list((tmp_path / "cache").glob("rf_relax_*.py"))) == 1
    assert not list((tmp_path / "cache").rglob("*.tmp"))
