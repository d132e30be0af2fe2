"""The layers by their imports, read from the source (AST): no import circle in the core at any
level (function bodies included; ``if TYPE_CHECKING:`` blocks excluded), no circle of
module-level imports anywhere, no module-level import of the plug-ins (``models/``,
``protocols/``) from the core, and no import of the applications (``rheoframe.apps``) from the
core or the plug-ins at any level."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: import name -> folder (the package-dir mapping of pyproject.toml)
PACKAGES = {"rheoframe": ROOT / "rheoframe", "rheoframe.models": ROOT / "models",
            "rheoframe.protocols": ROOT / "protocols"}
PLUG_INS = ("rheoframe.models", "rheoframe.protocols")
#: Subpackages whose methods import their own drivers back (``Sweep.run`` -> ``sweep.run``,
#: ``FitResult.plot`` -> ``fit.output``): outside the core circle check.
NOT_CORE = ("rheoframe.fit", "rheoframe.sweep")
#: The applications: they may import anything; nothing imports them (the CLI names its
#: sub-commands' modules as strings).
APPS = "rheoframe.apps"


def _modules() -> dict[str, Path]:
    out = {}
    for package, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if package == "rheoframe" and parts[0] in ("models", "protocols"):
                continue
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The module of ours that ``name`` (a module or ``module.attribute``) is in."""
    for candidate in sorted(MODULES, key=len, reverse=True):
        if name == candidate or name.startswith(candidate + "."):
            return candidate
    return None


def imports(module: str) -> list[tuple[str, bool]]:
    """``(imported module of ours, at module level)`` for every import in ``module``."""
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found: list[tuple[str, bool]] = []

    def visit(node: ast.AST, top: bool) -> None:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.orelse:
                visit(child, top)
            return
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1]
                                + ([node.module] if node.module else []))
            names = [f"{base}.{a.name}" for a in node.names]
        for name in names:
            target = _resolve(name)
            if target and target != module:
                found.append((target, top))
        inner = top and not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef
                                        | ast.Lambda)
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    for statement in tree.body:
        visit(statement, True)
    return found


def circles(modules, module_level_only: bool) -> list[list[str]]:
    """Strongly connected components (more than one module) of the import graph."""
    graph = {m: {t for t, top in imports(m) if t in modules and (top or not module_level_only)}
             for m in modules}
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def connect(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            connect(v)
    return out


def test_the_reader_sees_the_modules_and_their_imports():
    assert {"rheoframe.constitutive.model", "rheoframe.solving.creep", "rheoframe.models.tissue",
            "rheoframe.protocols.base", "rheoframe.models.vertex.rkc"} <= set(MODULES)
    # in respond():
    assert ("rheoframe.solving.drive", False) in imports("rheoframe.constitutive.model")
    assert ("rheoframe.flow", True) in imports("rheoframe.constitutive.model")
    assert not any(t == "rheoframe.constitutive.model"
                   for t, _ in imports("rheoframe.solving.creep"))


def test_the_reader_finds_a_circle(monkeypatch):
    """The check itself on the shape of the circle it guards against: a module importing
    another in a function, and that one importing it back at module level."""
    import sys

    fake = {"a": [("b", False)], "b": [("a", True)], "c": [("a", True)]}
    monkeypatch.setattr(sys.modules[__name__], "imports", fake.__getitem__)
    assert circles(["a", "b", "c"], module_level_only=False) == [["a", "b"]]
    assert circles(["a", "b", "c"], module_level_only=True) == []


def test_no_import_circle_in_the_core_at_any_level():
    core = [m for m in MODULES if not m.startswith((*PLUG_INS, *NOT_CORE, APPS))]
    assert circles(core, module_level_only=False) == []


def test_no_module_level_import_circle_anywhere():
    assert circles(list(MODULES), module_level_only=True) == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES
                                            if not m.startswith((*PLUG_INS, APPS))))
def test_the_core_imports_no_plug_in_at_module_level(module):
    plug_ins = sorted({t for t, top in imports(module) if top and t.startswith(PLUG_INS)})
    assert plug_ins == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES if not m.startswith(APPS)))
def test_nothing_outside_the_applications_imports_them(module):
    assert [t for t, _ in imports(module) if t.startswith(APPS)] == []


def test_the_applications_are_where_they_belong():
    """The modules that make figures, run the paper's loop and parse the command line."""
    assert {"rheoframe.apps.cli", "rheoframe.apps.figures", "rheoframe.apps.paper",
            "rheoframe.apps.fit_cli", "rheoframe.apps.sweep_cli",
            "rheoframe.apps.cache_cli"} <= set(MODULES)
    assert ("rheoframe.models", True) in imports("rheoframe.apps.figures")


def test_protocols_never_look_inside_a_material():
    """No protocol imports a material's insides (the state layout, the binding, the compiled
    code, the solver kernels): periodic states, like steady states, are the material's
    capability (``Material.periodic_state``, :mod:`rheoframe.solving.periodic`)."""
    inside = ("rheoframe.constitutive.layout", "rheoframe.solving.bind",
              "rheoframe.constitutive.codegen", "rheoframe.constitutive.unknowns",
              "rheoframe.solving.steady", "rheoframe.solving.integrate",
              "rheoframe.solvers.rosenbrock")
    protocols = [m for m in MODULES if m.startswith("rheoframe.protocols")]
    assert "rheoframe.protocols.oscillatory" in protocols
    for module in protocols:
        assert not [t for t, _ in imports(module) if t in inside], module
    assert not [t for t, _ in imports("rheoframe.protocols.oscillatory")
                if t.startswith("rheoframe.solvers")]
