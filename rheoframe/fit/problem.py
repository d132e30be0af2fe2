"""The least-squares problem: parameter layout, weighted residuals and their Jacobian.

A :class:`FitProblem` joins a model class, any number of :class:`Dataset` s and the choice of
which parameters vary.  Every other parameter is fixed, globally (``fixed``) or per data set
(``Dataset.fixed``, e.g. ``p0`` per curve).  Residuals are ``(model - data) / error`` over
every observed column of every data set; a data set without errors has unit weights (and
the fit then scales the covariance by the reduced chi-square).

**Jacobian.**  Central finite differences of the residuals (the default), ``h_j = 1e-4
max(|theta_j|, 1e-3)`` (one-sided where a bound is nearer than ``h_j``), with the model
integrated at ``rtol = 1e-10`` so that the integration error (~1e-10) stays far below the
difference quotient's sensitivity.  One Jacobian costs ``2 k`` model evaluations of every
data set (``k`` varied parameters).  ``jacobian="sensitivity"`` integrates forward
sensitivities instead (:mod:`rheoframe.fit.sensitivities`: one augmented solve per startup,
the implicit function theorem at steady states; central differences for other protocols):
~1e4 times more accurate at the same ``rtol`` but, through the generic compiled kernel on
the ``m (1 + k)`` augmented unknowns, 2-4 times slower per Jacobian, so not the default
(measured by ``benchmarks/fit_jacobian.py``, tabled in ``docs/fitting.md``).
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from rheoframe.constitutive.fields import Parameter
from rheoframe.fit.dataset import Dataset
from rheoframe.fit.mapping import SCALES

__all__ = ["FitProblem", "model_class", "JACOBIANS"]

JACOBIANS = ("central", "forward", "2-point", "sensitivity")
_FAILED = 1e8   # residual returned where a trial parameter set cannot be integrated


def model_class(model) -> type:
    """A model class from a class, a name in :mod:`rheoframe.models` or
    ``"package.module:Class"``.
    """
    if isinstance(model, type):
        return model
    if not isinstance(model, str):
        raise TypeError(f"model must be a class or a name, got {type(model).__name__}")
    if ":" in model:
        module, _, name = model.partition(":")
        return getattr(importlib.import_module(module), name)
    import rheoframe.models as models

    cls = getattr(models, model, None)
    if not isinstance(cls, type):
        raise ValueError(f"unknown model {model!r}; known: {sorted(models.__all__)} or "
                         f"'package.module:Class'")
    return cls


def _specs(cls: type) -> dict[str, Parameter]:
    getter = getattr(cls, "parameter_specs", None)
    specs = getter() if callable(getter) else getattr(cls, "_parameter_specs", None)
    if specs is None:
        raise TypeError(f"{cls.__name__} does not declare its parameters")
    if not isinstance(specs, Mapping):
        specs = {p.name: p for p in specs}
    return dict(specs)


def _open_bound(value: float, closed: bool, toward: float) -> float:
    """A bound the solver may touch: the Parameter's own if closed, else nudged inside."""
    if not np.isfinite(value) or closed:
        return value
    return value + 1e-9 * max(abs(value), 1.0) * np.sign(toward - value)


class FitProblem:
    """Weighted least squares of one model against several data sets.

    Parameters
    ----------
    model : type or str
        A :class:`~rheoframe.constitutive.model.ConstitutiveModel` subclass, a name in
        :mod:`rheoframe.models` (``"TissueModel"``) or ``"package.module:Class"``.
    datasets : sequence of Dataset
        The data; each may fix parameters of its own (``Dataset.fixed``).
    vary : list of str
        Parameters to fit: model parameters and observation scales
        (:data:`~rheoframe.fit.mapping.SCALES`, e.g. ``orientation_scale``).
    initial : dict, optional
        Starting values of varied parameters (default: each parameter's default); a value
        for a parameter not varied is refused (fix it instead).
    bounds : dict of str to (lower, upper), optional
        Narrower bounds than the Parameter's allowed range, for varied parameters only (a
        bound on a parameter not varied is refused).
    fixed : dict, optional
        Parameters fixed for every data set.
    solver : Solver, optional
        Integrator for the model (default: RODAS5 at ``rtol = 1e-10``).
    jacobian : {"central", "forward", "2-point", "sensitivity"}
        Central or forward differences with the steps above, scipy's own ``"2-point"``, or
        forward sensitivities (``"sensitivity"``; central differences for data sets whose
        protocol they do not cover).
    """

    def __init__(self, model, datasets: Sequence[Dataset], vary: Iterable[str], *,
                 initial: Mapping | None = None, bounds: Mapping | None = None,
                 fixed: Mapping | None = None, solver=None, jacobian: str = "central") -> None:
        self.model = model_class(model)
        self.datasets = list(datasets)
        if not self.datasets:
            raise ValueError("a fit needs at least one data set")
        if not all(isinstance(d, Dataset) for d in self.datasets):
            raise TypeError("datasets must be Dataset objects (see rheoframe.fit.load_dataset)")
        if jacobian not in JACOBIANS:
            raise ValueError(f"jacobian must be one of {JACOBIANS}, got {jacobian!r}")
        self.jacobian_method = jacobian
        self.specs = {**_specs(self.model), **{k: s.parameter for k, s in SCALES.items()}}
        self.vary = list(vary)
        if not self.vary:
            raise ValueError("vary must name at least one parameter")
        for name in [*self.vary, *(initial or {}), *(bounds or {}), *(fixed or {})]:
            if name not in self.specs:
                raise ValueError(f"{self.model.__name__} has no parameter {name!r}; "
                                 f"parameters: {sorted(self.specs)}")
        if len(set(self.vary)) != len(self.vary):
            raise ValueError(f"vary lists a parameter twice: {self.vary}")
        self._check_varied(initial or {}, bounds or {})
        self.fixed = {k: self.specs[k].validate(v) for k, v in (fixed or {}).items()}
        for d in self.datasets:
            for k, v in d.fixed.items():
                if k not in self.specs:
                    raise ValueError(f"{d.source}: fixed parameter {k!r} is not a parameter "
                                     f"of {self.model.__name__}")
                self.specs[k].validate(v)
        for name in self.vary:
            where = ["fixed"] * (name in self.fixed) + [d.source for d in self.datasets
                                                        if name in d.fixed]
            if where:
                raise ValueError(f"{name!r} is both varied and fixed (in {', '.join(where)})")
        for name, spec in self.specs.items():
            if spec.default is None and name not in self.vary and name not in self.fixed:
                for d in self.datasets:
                    if name not in d.fixed:
                        raise ValueError(f"{d.source}: parameter {name!r} ({spec.description})"
                                         f" has no default: vary it or fix it")
        self.lower, self.upper = self._bounds(bounds or {})
        self.theta0 = self._initial(initial or {})
        self.solver = solver if solver is not None else self._default_solver()
        self.weighted = [d.weighted for d in self.datasets]
        if len({*self.weighted}) > 1 or any(d.errors and not d.weighted for d in self.datasets):
            raise ValueError("give standard errors for every observed column of every data "
                             "set, or for none (then the errors are estimated from the "
                             "scatter)")
        self.n_points = sum(d.n_points for d in self.datasets)
        self.failures = 0
        self._grids = {id(d): d.grid() for d in self.datasets}
        self._check_axes()

    # --- layout ------------------------------------------------------------------------

    @staticmethod
    def _default_solver():
        from rheoframe.solvers import Rosenbrock

        return Rosenbrock(rtol=1e-10)

    def _check_varied(self, initial: Mapping, bounds: Mapping) -> None:
        """``ValueError`` for a start value or bounds of a parameter that is not varied
        (they would be ignored: the parameter keeps its fixed or default value).
        """
        advice = {"bounds": "add it to vary, or drop the bounds",
                  "initial": "add it to vary, or give the value in fixed to hold it there"}
        for what, given in (("bounds", bounds), ("initial", initial)):
            for name in given:
                if name not in self.vary:
                    raise ValueError(f"{what}[{name!r}] is given but {name!r} is not varied "
                                     f"(vary = {self.vary}): {advice[what]}")

    def _bounds(self, bounds: Mapping) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [], []
        for name in self.vary:
            spec = self.specs[name]
            a = _open_bound(spec.lower, spec.closed in ("lower", "both"), spec.upper)
            b = _open_bound(spec.upper, spec.closed in ("upper", "both"), spec.lower)
            if name in bounds:
                try:
                    u, v = (float(t) for t in bounds[name])
                except (TypeError, ValueError):
                    raise ValueError(f"bounds[{name!r}] must be a pair (lower, upper), got "
                                     f"{bounds[name]!r}") from None
                if not (u < v) or u < spec.lower or v > spec.upper:
                    raise ValueError(f"bounds[{name!r}] = ({u:g}, {v:g}) must be increasing "
                                     f"and within {spec.allowed()}")
                a, b = max(a, u), min(b, v)
            lo.append(a)
            hi.append(b)
        return np.array(lo), np.array(hi)

    def _initial(self, initial: Mapping) -> np.ndarray:
        theta = []
        for name, a, b in zip(self.vary, self.lower, self.upper, strict=True):
            spec = self.specs[name]
            value = initial.get(name, spec.default)
            if value is None:
                raise ValueError(f"parameter {name!r} has no default: give initial.{name}")
            value = spec.validate(value)
            if not a <= value <= b:
                raise ValueError(f"initial {name} = {value:g} is outside its bounds "
                                 f"[{a:g}, {b:g}]")
            theta.append(value)
        return np.array(theta, dtype=float)

    def values(self, theta: np.ndarray, dataset: Dataset | None = None) -> dict[str, float]:
        """All parameter values (varied, fixed globally and, with ``dataset``, its own)."""
        out = {**self.fixed, **(dataset.fixed if dataset is not None else {})}
        out.update(zip(self.vary, (float(t) for t in theta), strict=True))
        return out

    # --- model evaluation ----------------------------------------------------------------

    def predict(self, theta: np.ndarray, dataset: Dataset, x: np.ndarray | None = None, *,
                solver=None) -> dict[str, np.ndarray]:
        """Model columns for ``dataset`` at its x values (or at ``x``), scales applied;
        integrated with ``solver`` (default: the problem's).
        """
        values = self.values(theta, dataset)
        model_values = {k: v for k, v in values.items() if k not in SCALES}
        material = self.model(**model_values)
        grid = self._grids.get(id(dataset)) if x is None else None
        cols = (grid or dataset.grid(x)).run(material, solver=solver or self.solver)
        for name, scale in SCALES.items():
            cols = scale.apply(cols, values.get(name, scale.parameter.default))  # type: ignore[arg-type]
        return cols

    def _check_axes(self) -> None:
        for d in self.datasets:
            cols = self.predict(self.theta0, d)
            d.grid().check_axis(cols, d.source)
            missing = [c for c in d.observed if c not in cols]
            if missing and not d.explicit_columns and len(missing) < len(d.observed):
                warnings.warn(f"{d.source}: column(s) {missing} are not outputs of "
                              f"{self.model.__name__} under {d.protocol} and are not "
                              f"fitted", stacklevel=3)
                for c in missing:
                    d.observed.pop(c)
                    d.errors.pop(c, None)
                self.n_points = sum(ds.n_points for ds in self.datasets)
                continue
            if missing:
                raise ValueError(f"{d.source}: column(s) {missing} are not outputs of "
                                 f"{self.model.__name__} under {d.protocol}; outputs: "
                                 f"{sorted(cols)}")

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Weighted residuals ``(model - data) / error``, shape ``(n_points,)``."""
        return np.concatenate([self._residuals_of(theta, d) for d in self.datasets])

    def _residuals_of(self, theta: np.ndarray, d: Dataset) -> np.ndarray:
        """The weighted residuals of one data set (``_FAILED`` where it cannot be run)."""
        from rheoframe.solvers import SolverError

        try:
            cols = self.predict(theta, d)
        except (SolverError, ValueError, FloatingPointError):
            self.failures += 1
            return np.full(d.n_points, _FAILED)
        parts = []
        for name, obs in d.observed.items():
            r = cols[name] - obs
            if name in d.errors:
                r = r / d.errors[name]
            parts.append(np.where(np.isfinite(r), r, _FAILED))
        return np.concatenate(parts)

    def jacobian(self, theta: np.ndarray, r0: np.ndarray | None = None) -> np.ndarray:
        """``d residuals / d theta``, shape ``(n_points, k)``: by forward sensitivities
        (``"sensitivity"``, :mod:`rheoframe.fit.sensitivities`; central differences for a
        data set they do not cover) or by finite differences.
        """
        theta = np.asarray(theta, dtype=float)
        if self.jacobian_method != "sensitivity":
            return self._differences(self.residuals, theta, r0,
                                     self.jacobian_method == "central")
        from rheoframe.fit.sensitivities import dataset_jacobian
        from rheoframe.material import NotSupported
        from rheoframe.solvers import SolverError

        blocks = []
        for d in self.datasets:
            try:
                block = dataset_jacobian(self, theta, d)
            except (SolverError, ValueError, FloatingPointError, NotSupported):
                block = None
            if block is None or not np.all(np.isfinite(block)):
                block = self._differences(lambda th, d=d: self._residuals_of(th, d), theta,
                                          None, True)
            blocks.append(block)
        return np.vstack(blocks)

    def _differences(self, fun, theta: np.ndarray, r0: np.ndarray | None,
                     central: bool) -> np.ndarray:
        """``d fun / d theta`` by central (or forward) differences with the steps above."""
        if r0 is None and not central:
            r0 = fun(theta)
        columns = []
        for j, t in enumerate(theta):
            h = 1e-4 * max(abs(t), 1e-3)
            up, down = t + h <= self.upper[j], t - h >= self.lower[j]
            if central and up and down:
                columns.append((fun(self._shift(theta, j, h))
                                - fun(self._shift(theta, j, -h))) / (2 * h))
                continue
            if r0 is None:
                r0 = fun(theta)
            s = h if up else -h
            columns.append((fun(self._shift(theta, j, s)) - r0) / s)
        return np.stack(columns, axis=1)

    @staticmethod
    def _shift(theta: np.ndarray, j: int, h: float) -> np.ndarray:
        out = theta.copy()
        out[j] += h
        return out
