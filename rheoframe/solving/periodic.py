"""Periodic states under a periodic flow: Newton shooting, or plain integration until periodic.

A material that can restart from a given state (``capabilities.restart``) is advanced one
period at a time, ``respond(flow, times, initial=state)``: the flow is periodic, so every
period is integrated from ``t = 0`` and reported from ``t = k T``.  The periodic state is
found by Newton shooting on the half-period map (finite-difference monodromy matrix), which
costs a few dozen periods however slowly the transient decays (strain-driven fluidity
relaxes over a strain of order one, i.e. ``~1/(4 g0)`` periods), or by plain integration
until two consecutive periods agree; either way it is verified by integrating more periods
and reporting their difference.  A material that cannot restart is run once for
``cycles`` periods (:func:`single_run`).

The shooting works on the state by field name through one unscaled
:class:`~rheoframe.constitutive.layout.StateLayout` (every component of every field), whatever the
material's own unknowns are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.constitutive.layout import StateLayout
from rheoframe.flow import Flow
from rheoframe.solvers import Rosenbrock, SolverError
from rheoframe.validation import Choice, Integer, Real

if TYPE_CHECKING:
    from rheoframe.material import Material

__all__ = ["PeriodicState", "periodic_state", "single_run", "METHODS", "SOLVER"]

#: How the periodic state is sought (:func:`periodic_state`).
METHODS = ("shooting", "integrate")
#: A continuum model's integrator for periodic states unless given one: tight, for the
#: shooting's finite-difference Jacobian.
SOLVER = Rosenbrock(rtol=1e-10)
#: The checks of the settings of :func:`periodic_state` and :func:`single_run`.
RULES: dict[str, Callable[[str, Any], Any]] = {
    "cycles": Integer(1), "points_per_cycle": Integer(2), "tol": Real(0.0, 1.0),
    "method": Choice(METHODS), "max_cycles": Integer(1)}


@dataclass(frozen=True, eq=False)
class PeriodicState:
    """The periodic response of a material to a periodic flow.

    Attributes
    ----------
    response : Response
        The verified last period (time from the start of the flow), or, from
        :func:`single_run`, the whole run with the last period at :attr:`window`.
    periodicity : float
        ``max |S_k+1 - S_k| / max |S_k|`` between the last two periods (shear stress).
    periods : int
        Periods integrated in all (transient, shooting, verification).
    window : slice
        The last period within ``response`` (all of it unless from :func:`single_run`).
    """

    response: Response
    periodicity: float
    periods: int
    window: slice = field(default_factory=lambda: slice(None))


def _located(exc: Exception, where: str) -> Exception:
    """``exc`` with ``where`` in front of its message, its type and attributes kept."""
    try:
        out = type(exc)(f"{where}: {exc}")
    except Exception:          # an exception type with another signature
        return exc
    out.__dict__.update(exc.__dict__)
    return out


def _period(flow: Flow) -> float:
    """The period ``2 pi / frequency`` of a harmonic ``flow``; ``ValueError`` otherwise."""
    if not isinstance(flow, Flow) or flow.frequency is None:
        raise ValueError(f"flow must be a periodic Flow (a harmonic rate, e.g. "
                         f"Flow.oscillatory_shear), got {flow!r}")
    return 2 * np.pi / flow.frequency


def _checked(**settings) -> dict:
    return {name: RULES[name](name, value) for name, value in settings.items()}


def _change(first: np.ndarray, second: np.ndarray) -> float:
    """``max |second - first| / max |second|``."""
    return np.abs(second - first).max() / np.abs(second).max()


def _not_periodic(periods: int, change: float, tol: float) -> SolverError:
    return SolverError(f"not periodic after {periods} periods (change {change:.2e} > tol "
                       f"{tol:g})")


def _reflection(layout: StateLayout) -> np.ndarray:
    """Signs of the state vector's entries under ``y -> -y``: tensors' ``xy`` flip."""
    return np.array([-1.0 if v.component == "xy" else 1.0 for v in layout.variables])


def _last_state(response: Response) -> dict:
    return {name: values[-1] for name, values in response.fields.items()}


@dataclass(frozen=True)
class _Periods:
    """A restartable material under a periodic flow, advanced period by period."""

    material: Material
    flow: Flow
    period: float
    options: dict

    def run(self, state: dict | None, k: int, n: int, span: float = 1.0) -> Response:
        """Period ``k`` (or its first ``span`` fraction) from ``state`` (``None``: rest) at
        ``n`` outputs; errors name the period.
        """
        times = span * self.period * np.linspace(0.0, 1.0, n)
        where = f"period {k} (t = {k * self.period:.6g} to {(k + span) * self.period:.6g})"
        try:
            r = self.material.respond(self.flow, times, initial=state, **self.options)
        except ValueError as exc:
            if state is None:
                raise _located(exc, where) from None
            # a state the integration itself produced was refused: a numerical failure
            raise SolverError(f"{where}: the state reached by integration was rejected: "
                              f"{exc}; tighten the solver tolerances or use fewer, longer "
                              f"steps (max_step)") from None
        except SolverError as exc:
            raise _located(exc, where) from None
        return dataclasses.replace(r, time=times + k * self.period)

    def half(self, x: np.ndarray, layout: StateLayout, k: int, n: int):
        """The half-period map followed by the reflection ``y -> -y``: ``R P_half(x)``, and
        each component's largest magnitude over the half period.

        ``gd(t + T/2) = -gd(t)`` and a frame-invariant model commutes with the reflection
        ``R`` (tensors' ``xy`` components change sign), so a fixed point of ``R P_half`` is
        periodic; ``R`` turns the near-neutral mode of the orientation's mean (it relaxes at
        the fluidity, ~0 at small amplitude) into a well-conditioned one.
        """
        r = self.run(layout.unpack(x), k, n, span=0.5)
        path = np.array([layout.pack({name: v[i] for name, v in r.fields.items()})
                         for i in range(n)]) * _reflection(layout)
        return path[-1], np.abs(path).max(axis=0)

    def shoot(self, state: dict, k: int) -> tuple[dict, int]:
        """Newton on ``x -> R P_half(x) - x`` (see :meth:`half`) in variables scaled by
        each component's size over the half period, with a finite-difference Jacobian.

        Directions along which ``R P_half - I`` is singular to within the integration's
        accuracy (modes that relax over ~1e6 periods or more: the fluidity at amplitudes
        below ~1e-6) are left as the transient from rest left them: a Newton step there
        would only amplify the integration error.  An accelerator only: returns the best
        iterate and the periods it cost; :func:`periodic_state` verifies periodicity.
        """
        layout = StateLayout.of_state(state)
        x = layout.pack(state)
        free = np.flatnonzero(x != 0.0)          # identically-zero components stay zero
        halves, best, best_norm, stalls = 0, x, np.inf, 0
        for iteration in range(8):
            try:
                px, size = self.half(x, layout, k, 17)
            except (SolverError, ValueError):    # a Newton step left the valid states
                if iteration == 0:
                    raise
                break
            halves += 1
            scale = np.maximum(np.maximum(size, np.abs(x)), 1e-300)[free]
            residual = (px - x)[free] / scale
            norm = np.abs(residual).max()
            stalls = 0 if norm < 0.5 * best_norm else stalls + 1
            if norm < best_norm:
                best, best_norm = px, norm
            if norm <= 1e-10 or stalls == 2:     # converged, or at the integration's accuracy
                break
            M = np.empty((free.size, free.size))
            for col, j in enumerate(free):
                xp = x.copy()
                xp[j] += 1e-4 * scale[col]
                M[:, col] = (self.half(xp, layout, k, 2)[0] - px)[free] / (1e-4 * scale)
                halves += 1
            U, sv, Vt = np.linalg.svd(M - np.eye(free.size))
            keep = sv > 1e-6
            x = x.copy()
            x[free] += scale * (Vt[keep].T @ ((U[:, keep].T @ -residual) / sv[keep]))
        return layout.unpack(best), (halves + 1) // 2


def periodic_state(material, flow: Flow, *, cycles: int = 3, points_per_cycle: int = 256,
                   tol: float = 1e-6, method: str = "shooting", max_cycles: int = 20_000,
                   **options) -> PeriodicState:
    """The periodic response of a restartable ``material`` to the periodic ``flow``.

    Parameters
    ----------
    material : Material
        With ``capabilities.restart`` (``respond(flow, times, initial=state)``).
    flow : Flow
        A harmonic flow (period ``T = 2 pi / flow.frequency``), e.g. oscillatory shear.
    cycles : int
        Periods integrated from rest before the shooting starts (``>= 1``).
    points_per_cycle : int
        Outputs in the returned period, ``>= 2`` (its end included: ``points_per_cycle + 1``).
    tol : float
        Largest accepted period-to-period change of the shear stress (relative,
        ``0 < tol < 1``).
    method : {"shooting", "integrate"}
        Newton shooting on the reflected half-period map, then up to 12 more periods of plain
        integration to polish it, or plain integration only, up to ``max_cycles`` periods.
    max_cycles : int
        Period limit of ``method="integrate"``.
    **options
        Passed to ``material.respond`` (e.g. ``solver``).

    Returns
    -------
    PeriodicState
        The last period, verified periodic to ``tol`` against the one before.

    Raises
    ------
    ValueError
        For a flow that is not harmonic or a setting out of range (naming it).
    SolverError
        If an integration fails (the message names the period), the material refuses a
        state the integration reached, or the response is not periodic to ``tol``.
    """
    checked = _checked(cycles=cycles, points_per_cycle=points_per_cycle, tol=tol,
                       method=method, max_cycles=max_cycles)
    cycles, points_per_cycle, tol = checked["cycles"], checked["points_per_cycle"], checked["tol"]
    method, max_cycles = checked["method"], checked["max_cycles"]
    periods_of = _Periods(material, flow, _period(flow), options)
    state = _last_state(periods_of.run(None, 0, 2))
    k, periods = 1, 1
    if method == "shooting":
        for k in range(1, cycles):
            state = _last_state(periods_of.run(state, k, 2))
        k = periods = cycles
        state, used = periods_of.shoot(state, k)
        periods += used
    limit = max_cycles if method == "integrate" else periods + 12
    n = points_per_cycle + 1
    first = periods_of.run(state, k, n)
    periods += 1
    while True:
        second = periods_of.run(_last_state(first), k + 1, n)
        periods += 1
        change = _change(first.shear_stress, second.shear_stress)
        if change <= tol or periods >= limit:
            break
        first, k = second, k + 1
    if not change <= tol:
        raise _not_periodic(periods, change, tol)
    return PeriodicState(second, change, periods)


def single_run(material, flow: Flow, *, cycles: int = 3, points_per_cycle: int = 256,
               tol: float = 1e-6, **options) -> PeriodicState:
    """The periodic response from one run of ``cycles`` periods from rest, for materials
    that cannot restart from a given state (simulations): the last period, compared with
    the one before.

    Parameters
    ----------
    material, flow, points_per_cycle, tol
        As in :func:`periodic_state`.
    cycles : int
        Periods in the run (``>= 2``).
    **options
        Passed to ``material.respond``.

    Returns
    -------
    PeriodicState
        The whole run, its last period at ``window``.

    Raises
    ------
    ValueError
        If ``cycles < 2``, another setting is out of range or the flow is not harmonic.
    SolverError
        If the last two periods differ by more than ``tol``.
    """
    checked = _checked(cycles=cycles, points_per_cycle=points_per_cycle, tol=tol)
    cycles, n, tol = checked["cycles"], checked["points_per_cycle"], checked["tol"]
    period = _period(flow)
    if cycles < 2:
        raise ValueError(f"cycles = {cycles} must be >= 2 to check periodicity in a single "
                         f"run ({type(material).__name__} cannot restart)")
    r = material.respond(flow, period * np.arange(cycles * n + 1) / n, **options)
    last, before = slice(-n - 1, None), slice(-2 * n - 1, -n)
    change = _change(r.shear_stress[before], r.shear_stress[last])
    if not change <= tol:
        raise _not_periodic(cycles, change, tol)
    return PeriodicState(r, change, cycles, last)
