"""Fit Jacobians by forward sensitivities: one augmented solve per curve instead of ``2 k``.

For a data set whose columns come from one integration of a continuum model from rest
(``Startup``, ``PlanarExtension``) the state and its sensitivities ``S = dy/dtheta`` are
integrated together (:mod:`rheoframe.solving.sensitivity`; the fit's own solver on the augmented
system), from ``S(0) = dy0/dtheta`` (central differences of the packed rest state: it is
piecewise linear in the parameters, no integration).  For a flow curve (``FlowCurve``,
``ExtensionalFlowCurve``) the steady unknowns ``y*`` of each rate give, by the implicit
function theorem, ``dy*/dtheta = -J(y*)^{-1} df/dtheta``: exact, one small solve per rate.

The map from unknowns to the data's columns (fields, stress, the protocol's outputs,
observation scales) is the protocol's own code: it is evaluated at ``(theta + o e_j,
y + o S_j)`` for two offsets ``o`` by *replaying* the shifted trajectory through the
protocol (:class:`Replay`, a solver that returns a given trajectory, and a material that
returns given steady states), and differenced: central, ``o = +-h``, or one-sided second
order (``o = 0, h, 2h``) next to a bound, ``h = 1e-5 max(|theta_j|, 1e-3)``.  The map is
algebraic (for the tissue model a polynomial of degree <= 3 in ``y`` and ``theta``), so the
difference error, ``h^2 |g'''| / 6 + eps |g| / h``, stays near ``1e-11`` of the column;
no integration is differenced.

Any other protocol (a relaxation, a creep, a sweep, a startup with a threshold event) gets
central differences (:meth:`FitProblem.jacobian`'s ``"central"``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rheoframe.flow import Flow
from rheoframe.material import Material, NotSupported, SteadyState
from rheoframe.solvers import Solution, Solver
from rheoframe.solving.bind import bind
from rheoframe.solving.sensitivity import parameter_jacobian, sensitivity_system

__all__ = ["Replay", "dataset_jacobian", "SENSITIVE_PROTOCOLS", "STEP"]

#: Protocols whose Jacobian the sensitivities give (others: central differences).
SENSITIVE_PROTOCOLS = ("Startup", "PlanarExtension", "FlowCurve", "ExtensionalFlowCurve")
#: Relative step of the difference of the (algebraic) map from unknowns to columns.
STEP = 1e-5


class Replay(Solver):
    """A "solver" that returns a given trajectory: the protocol's output code run on it.

    Parameters
    ----------
    Y : ndarray, shape (n, m)
        The unknowns at the ``n`` output clock values.
    """

    def __init__(self, Y: np.ndarray) -> None:
        self.Y = np.ascontiguousarray(Y, dtype=float)

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        """``Y`` (``ValueError`` unless its shape is ``(s_out.size, y0.size)``)."""
        if event:
            raise NotSupported("a replayed trajectory locates no events")
        if self.Y.shape != (np.size(s_out), np.size(y0)):
            raise ValueError(f"replayed trajectory of shape {self.Y.shape}, asked for "
                             f"{(np.size(s_out), np.size(y0))}")
        return Solution(self.Y.copy(), {"steps": 0, "rejected": 0, "rhs_evaluations": 0,
                                        "jacobian_evaluations": 0, "lu_decompositions": 0})

    def describe(self) -> dict:
        """``{"name": "replay"}``."""
        return {"name": "replay"}

    def bounded(self, max_step: float) -> Solver:
        """Itself: nothing is integrated."""
        return self


class _Recording(Solver):
    """Integrates the augmented system of ``model`` under ``flow`` with ``base`` and keeps
    the sensitivities; returns the state part as its solution.
    """

    def __init__(self, base: Solver, model, flow: Flow, wrt: tuple[str, ...],
                 S0: np.ndarray, sink: _Recording | None = None) -> None:
        self.base, self.model, self.flow, self.wrt, self.S0 = base, model, flow, wrt, S0
        self.sink = self if sink is None else sink     # where Y and S are kept
        self.Y: np.ndarray | None = None
        self.S: np.ndarray | None = None

    def solve(self, system, y0, c, s_out, event=None, jumps=None) -> Solution:
        if event:
            raise NotSupported("events are not located with sensitivities")
        m, k = y0.size, len(self.wrt)
        waveform = "constant" if self.flow.frequency is None else "harmonic"
        zero = frozenset(f"{v['field']}_{v['component']}" for v in system.pruned)
        augmented = sensitivity_system(type(self.model), self.flow, system.clock, zero,
                                       waveform, self.wrt)
        z0 = np.concatenate([y0, self.S0.T.ravel()])
        sol = _state_controlled(self.base, augmented, m).solve(augmented, z0, c, s_out,
                                                               jumps=jumps)
        self.sink.Y = np.ascontiguousarray(sol.y[:, :m])
        self.sink.S = sol.y[:, m:].reshape(-1, k, m).transpose(0, 2, 1)     # (n, m, k)
        return Solution(self.sink.Y, sol.stats)

    def describe(self) -> dict:
        return {**self.base.describe(), "sensitivities": list(self.wrt)}

    def bounded(self, max_step: float) -> Solver:
        return _Recording(self.base.bounded(max_step), self.model, self.flow, self.wrt,
                          self.S0, self.sink)


def _state_controlled(solver: Solver, augmented, m: int) -> Solver:
    """``solver`` with the step error measured on the ``m`` state unknowns only.

    The sensitivities leave the error measure (an absolute tolerance of ``1e300``: CVODES'
    ``errconS = False``): some are identically zero (the orientation does not depend on
    the perimeter's parameters), and a relative measure on their round-off would shrink
    the steps 13-fold.  The kernel's error is the RMS over all ``m (1 + k)`` unknowns, so
    ``rtol`` is divided by ``sqrt(1 + k)`` to measure the state as a solve of the state
    alone would: the state takes the steps it takes without sensitivities, and the
    sensitivities, integrated by the same method on the same steps with the exact
    Jacobian, follow at that accuracy (measured in ``docs/fitting.md``).
    """
    labels = augmented.labels()
    atol = getattr(solver, "atol", None)
    if atol is None or not dataclasses.is_dataclass(solver):
        return solver
    own = atol if isinstance(atol, dict) else {label: atol for label in labels[:m]}
    wide = {**{label: own.get(label, own.get("default", 1e-14)) for label in labels[:m]},
            **{label: 1e300 for label in labels[m:]}}
    return dataclasses.replace(solver, atol=wide,
                               rtol=solver.rtol / np.sqrt(len(labels) / m))


class _SteadyReplay(Material):
    """A material that answers ``steady_states`` with given stresses and fields."""

    def __init__(self, model, stress: np.ndarray, fields: dict) -> None:
        self.model, self.stress, self.fields = model, stress, fields

    def respond(self, flow, times, **options):
        raise NotSupported("a replayed steady state has no response")

    @property
    def parameters(self) -> dict[str, float]:
        return self.model.parameters

    def steady_states(self, kind, rates, **options):
        return SteadyState(self.stress, self.fields, method="replay")

    def __repr__(self) -> str:
        return repr(self.model)


def _offsets(t: float, lower: float, upper: float) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and weights of the derivative at ``t``: central inside the bounds, one-sided
    second order (``0, h, 2h`` or ``0, -h, -2h``) next to one.
    """
    h = STEP * max(abs(t), 1e-3)
    if t - h >= lower and t + h <= upper:
        return np.array([-h, h]), np.array([-0.5, 0.5]) / h
    s = h if t + 2 * h <= upper else -h
    return np.array([0.0, s, 2 * s]), np.array([-1.5, 2.0, -0.5]) / s


def dataset_jacobian(problem, theta: np.ndarray, dataset) -> np.ndarray | None:
    """``d residuals / d theta`` of one data set, shape ``(rows, k)`` (its observed columns
    one after the other, as :meth:`FitProblem.residuals` lays them), by sensitivities;
    ``None`` where its protocol is not in :data:`SENSITIVE_PROTOCOLS` or the model has no
    symbolic law (the caller then differences).

    Raises
    ------
    SolverError, ValueError
        Where the model cannot be integrated at ``theta`` (as the residuals would).
    """
    from rheoframe.fit.mapping import SCALES

    grid = problem._grids[id(dataset)]
    if grid.name not in SENSITIVE_PROTOCOLS or getattr(grid.protocol, "threshold", None) \
            is not None or not callable(getattr(problem.model, "evolution", None)):
        return None
    theta = np.asarray(theta, dtype=float)
    wrt = tuple(n for n in problem.vary if n not in SCALES)
    plans = [_offsets(t, a, b) for t, a, b in zip(theta, problem.lower, problem.upper,
                                                  strict=True)]

    def model_at(th: np.ndarray):
        return problem.model(**{k: v for k, v in problem.values(th, dataset).items()
                                if k not in SCALES})

    def shifted(j: int, o: float) -> np.ndarray:
        th = theta.copy()
        th[j] += o
        return th

    model = model_at(theta)
    if grid.name in ("Startup", "PlanarExtension"):
        replays = _startup(problem, theta, dataset, grid, model, wrt, plans, model_at,
                           shifted)
    else:
        replays = _flow_curve(problem, theta, dataset, grid, model, wrt, plans, model_at,
                              shifted)
    J = np.zeros((dataset.n_points, theta.size))
    for j, (offsets, weights) in enumerate(plans):
        for w, cols in zip(weights, replays(j, offsets), strict=True):
            parts = [cols[name] / dataset.errors[name] if name in dataset.errors
                     else cols[name] for name in dataset.observed]
            J[:, j] += w * np.concatenate(parts)
    return J


def _startup(problem, theta, dataset, grid, model, wrt, plans, model_at, shifted):
    """The replays of one integration from rest with its sensitivities."""
    flow = grid.protocol.flow
    y0 = bind(model, flow).y0
    S0 = np.zeros((y0.size, len(wrt)))
    for i, name in enumerate(wrt):
        j = problem.vary.index(name)
        offsets, weights = plans[j]
        for o, w in zip(offsets, weights, strict=True):
            S0[:, i] += w * (bind(model_at(shifted(j, o)), flow).y0 if o else y0)
    recording = _Recording(problem.solver, model, flow, wrt, S0)
    base = problem.predict(theta, dataset, solver=recording)
    Y, S = recording.Y, recording.S

    def replays(j: int, offsets: np.ndarray) -> list[dict]:
        name = problem.vary[j]
        column = S[:, :, wrt.index(name)] if name in wrt else 0.0
        return [base if o == 0 else problem.predict(shifted(j, o), dataset,
                                                    solver=Replay(Y + o * column))
                for o in offsets]

    return replays


def _flow_curve(problem, theta, dataset, grid, model, wrt, plans, model_at, shifted):
    """The replays of steady states with their implicit-function sensitivities."""
    from rheoframe.solving.steady import steady_fields

    kind, rates = grid.protocol.kind, np.asarray(grid.protocol.rates, dtype=float)
    steady = model.steady_states(kind, rates, **grid.protocol.options)
    stress, fields = steady.stress, steady.fields
    params = model.parameters
    states = []
    for i, rate in enumerate(rates):
        b = bind(model, Flow.of_kind(kind, float(rate)))
        system, c = b.system, b.constants
        y = b.layout.pack({k: v[i] for k, v in fields.items()}, params, float(rate))
        zero = frozenset(f"{v['field']}_{v['component']}" for v in system.pruned)
        augmented = sensitivity_system(type(model), b.flow, system.clock, zero, "constant",
                                       wrt)
        J = np.empty((y.size, y.size))
        system.jacobian(y, c, J)
        states.append((system, c, y, -np.linalg.solve(J, parameter_jacobian(augmented, y, c))))
    base = _steady_columns(problem, theta, dataset, grid, model, stress, fields)

    def replays(j: int, offsets: np.ndarray) -> list[dict]:
        name = problem.vary[j]
        out = []
        for o in offsets:
            if o == 0:
                out.append(base)
                continue
            th = shifted(j, o)
            moved = model_at(th)
            rows = []
            for (system, c, y, dy), rate in zip(states, rates, strict=True):
                yo, co = y, c
                if name in wrt:
                    yo = y + o * dy[:, wrt.index(name)]
                    co = c.copy()
                    co[system.parameters.index(name)] += o
                rows.append(steady_fields(moved, system, yo[None, :], co, float(rate)))
            out.append(_steady_columns(problem, th, dataset, grid, moved,
                                 np.concatenate([r[0] for r in rows]),
                                 {k: np.concatenate([r[1][k] for r in rows])
                                  for k in rows[0][1]}))
        return out

    return replays


def _steady_columns(problem, theta, dataset, grid, model, stress, fields) -> dict:
    """Columns of ``dataset`` (scales applied) from given steady states, through the
    protocol's own ``run``.
    """
    from rheoframe.fit.mapping import SCALES

    cols = grid.run(_SteadyReplay(model, stress, fields))
    values = problem.values(theta, dataset)
    for name, scale in SCALES.items():
        cols = scale.apply(cols, values.get(name, scale.parameter.default))
    return cols
