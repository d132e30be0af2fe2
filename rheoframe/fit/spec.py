"""The TOML fit spec read by ``rheoframe fit SPEC.toml --out DIR``.

::

    model = "TissueModel"                  # a name in rheoframe.models or "pkg.module:Class"
    vary = ["p0_star", "alpha", "beta", "tau_p"]

    [initial]                              # optional starting values (default: defaults)
    alpha = 0.3
    [bounds]                               # optional, within each parameter's range
    tau_p = [0.01, 1.0]
    [fixed]                                # optional, for every data set
    tau0 = 1.0
    [options]                              # optional solver settings
    starts = 1                             # multi-start: the initial point + random ones
    seed = 0
    jacobian = "central"                   # or "forward", "2-point", "sensitivity"
    rtol = 1e-10                           # integrator tolerance inside the fit
    scale_covariance = true                # scale the errors by the reduced chi2

    [[data]]
    protocol = "Startup"
    settings = { rate = 1e-3 }
    fixed = { p0 = 3.6 }
    file = "startup_3.60.csv"              # columns: strain, shear_stress, shear_stress_error
    # columns = ["shear_stress"]           # optional: which columns to fit (default: all)
    # x = "strain"                         # optional: the x column
    # sheet = "Sheet1"                     # optional: Excel sheet
    # label = "p0=3.60"                    # optional: name in figures and output files
    # relative_error = 0.02                # optional, no _error columns: error = 2 % |value|

    [[data]]                               # or straight from a sweep store, seed-averaged:
    store = "vertex_store"
    select = { p0 = 3.6 }
    columns = ["shear_stress", "perimeter"]

File and store paths are relative to the spec file.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from rheoframe.fit.data import from_store, load_dataset
from rheoframe.fit.problem import FitProblem

__all__ = ["load_spec", "problem_from_spec"]

_TOP = {"model", "vary", "initial", "bounds", "fixed", "options", "data"}
_DATA = {"protocol", "settings", "fixed", "file", "columns", "x", "sheet", "label", "store",
         "select", "error_floor", "relative_error"}
_OPTIONS = {"starts", "seed", "jacobian", "rtol", "max_nfev", "scale_covariance"}


def load_spec(path: str | Path) -> dict:
    """Parse and check the spec's structure (``ValueError`` naming the file and key)."""
    path = Path(path)
    try:
        spec = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"fit spec {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(spec) - _TOP
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {sorted(unknown)}; allowed: {sorted(_TOP)}")
    for key in ("model", "vary", "data"):
        if key not in spec:
            raise ValueError(f"{path}: missing required key {key!r}")
    if not isinstance(spec["vary"], list) or not all(isinstance(v, str) for v in spec["vary"]):
        raise ValueError(f"{path}: vary must be a list of parameter names")
    if not isinstance(spec["data"], list) or not spec["data"]:
        raise ValueError(f"{path}: give at least one [[data]] table")
    for i, d in enumerate(spec["data"]):
        bad = set(d) - _DATA
        if bad:
            raise ValueError(f"{path}: data[{i}] has unknown key(s) {sorted(bad)}; allowed: "
                             f"{sorted(_DATA)}")
        if ("file" in d) == ("store" in d):
            raise ValueError(f"{path}: data[{i}] needs exactly one of 'file' or 'store'")
        if "file" in d and "protocol" not in d:
            raise ValueError(f"{path}: data[{i}] needs 'protocol'")
        if "store" in d and "relative_error" in d:
            raise ValueError(f"{path}: data[{i}]: relative_error is for files; a store's "
                             f"errors come from the seeds (error_floor bounds them)")
    options = spec.get("options", {})
    bad = set(options) - _OPTIONS
    if bad:
        raise ValueError(f"{path}: [options] has unknown key(s) {sorted(bad)}; allowed: "
                         f"{sorted(_OPTIONS)}")
    if not isinstance(options.get("scale_covariance", False), bool):
        raise ValueError(f"{path}: [options] scale_covariance must be true or false, got "
                         f"{options['scale_covariance']!r}")
    return spec


def problem_from_spec(path: str | Path) -> tuple[FitProblem, dict]:
    """The :class:`FitProblem` a spec describes, and its ``[options]``."""
    path = Path(path)
    spec = load_spec(path)
    base = path.parent
    datasets = []
    for d in spec["data"]:
        if "file" in d:
            datasets.append(load_dataset(
                base / d["file"], d["protocol"], sheet=d.get("sheet"),
                settings=d.get("settings"), fixed=d.get("fixed"), columns=d.get("columns"),
                x=d.get("x"), label=d.get("label", Path(d["file"]).stem),
                relative_error=d.get("relative_error")))
        else:
            found = from_store(base / d["store"], d.get("columns", ["shear_stress"]),
                               select=d.get("select"), protocol=d.get("protocol"),
                               settings=d.get("settings"),
                               error_floor=d.get("error_floor", 0.0), label=d.get("label"))
            for ds in found:
                ds.fixed.update(d.get("fixed", {}))
            datasets.extend(found)
    options = dict(spec.get("options", {}))
    solver = None
    if "rtol" in options:
        from rheoframe.solvers import Rosenbrock

        solver = Rosenbrock(rtol=float(options["rtol"]))
    problem = FitProblem(spec["model"], datasets, spec["vary"], initial=spec.get("initial"),
                         bounds=spec.get("bounds"), fixed=spec.get("fixed"), solver=solver,
                         jacobian=options.get("jacobian", "central"))
    return problem, options
