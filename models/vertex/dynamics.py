"""Overdamped vertex dynamics under simple shear with Lees-Edwards boundaries.

``dx_n/dt = F_n / zeta + gd(t) y_n x_hat``.  Three schemes (``VertexParameters.scheme``):

``"paper"``
    Explicit Euler with the paper's step ``dt = dt_tilde l_min / F_max`` (capped at
    ``dt_max``) or a fixed step ``dt``.  The rate is evaluated at the middle of each step for
    both the vertices and the box strain (so they stay consistent).
``"adaptive"``
    Error-controlled explicit Euler with the embedded Heun-Euler error estimate: the local
    error of a step is ``max_n |dt/2 (v_n(x + dt v) - v_n(x))|`` (the Euler-Heun difference),
    kept below ``position_tol`` (length units), and the next step is ``dt 0.9 sqrt(tol / err)``
    (the local error is second order; at most 2x larger, and not larger right after a rejected
    step).  The velocity at the new positions is the next step's, so a step costs one force
    evaluation, as the paper's does.  A step is also capped so that no edge shrinks
    by more than ``move_fraction`` (default 1/2) of its length, to first order
    (``dt <= move_fraction l / (-dl/dt)`` over the shrinking edges): an edge cannot pass
    through zero length between two T1 checks, while vertices sliding along their edges or
    edges growing do not limit the step.  The box strain advances exactly
    (``rate / w [sin w t]`` for a harmonic rate); the vertices' affine motion is part of the
    error estimate.  The step does not shrink with the single shortest edge of the tissue; it
    is bounded by the stability of explicit Euler (``dt < 2 / lambda_max``, about 0.17 here).

``"rkc"`` (default)
    Error-controlled damped Runge-Kutta-Chebyshev (second order, ``s`` stages chosen from a
    spectral-radius estimate), stable far beyond explicit Euler's bound; see
    :mod:`~rheoframe.models.vertex.rkc`.

In all, every step starts with the forces and a T1 pass when an edge is shorter than ``l_c``
(:func:`~rheoframe.models.vertex.t1.relax_topology` or ``resolve_t1``: T1s at step
boundaries) and checks that no cell has inverted and that every force is finite.  The whole
loop is compiled; it stops exactly at ``t_end``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import prange

from rheoframe.solvers import SolverError

from ._jit import kernel
from .energy import compute_forces
from .geometry import shrink_cap, unclosed_cells, wrap_positions
from .rkc import MIN_STEP, advance_rkc
from .system import System
from .t1 import relax_topology, resolve_t1

if TYPE_CHECKING:
    from rheoframe.response import Response

__all__ = ["advance", "check_box", "VertexRunError", "BoxTooSmallError", "CellInversionError",
           "NonFiniteStateError", "StepStallError", "MIN_STEP"]


class VertexRunError(Exception):
    """Base of the errors that stop a vertex run part-way; each carries what was reached.

    ``except VertexRunError as err`` catches all of them: :class:`CellInversionError`,
    :class:`BoxTooSmallError` and :class:`StepStallError` (also subclasses of
    :class:`~rheoframe.solvers.SolverError`) and :class:`NonFiniteStateError` (also a
    ``FloatingPointError``).

    Attributes
    ----------
    partial : Response or None
        The run's :class:`~rheoframe.response.Response` over the outputs recorded before
        the failure, exactly as the full run would have returned them up to there, with
        ``info["partial"] = True`` and ``info["error"]`` (the error's type and message).
        Set when the error leaves :meth:`VertexModel.respond
        <rheoframe.models.vertex.VertexModel.respond>` (or ``QuasistaticShear.run``); None
        when no output was reached (a failure before the first output time, or while the
        rest state is built).
    """

    partial: Response | None = None


class CellInversionError(SolverError, VertexRunError):
    """A cell area became non-positive: the step was too large for the configuration."""


class NonFiniteStateError(FloatingPointError, VertexRunError):
    """Vertex positions or forces became NaN or infinite."""


class BoxTooSmallError(SolverError, VertexRunError):
    """A cell stretched across half the periodic box: its minimum-image geometry is wrong."""


def check_box(tissue, time: float) -> None:
    """``BoxTooSmallError`` naming the cells, ``time`` and strain if some cell's polygon no
    longer closes under the minimum image (:func:`~.geometry.unclosed_cells`).
    """
    cells = unclosed_cells(tissue)
    if cells.size:
        raise BoxTooSmallError(
            f"cell(s) {', '.join(map(str, cells[:5]))} stretched across half the periodic box "
            f"(side {min(tissue.box):.4g}) by t = {time:.6g} (strain {tissue.strain:.6g}): their "
            f"minimum-image polygons no longer close, so areas and forces would be wrong; the "
            f"tissue is too small for this strain, use more cells"
        )


class StepStallError(SolverError, VertexRunError):
    """The time step fell below :data:`MIN_STEP`: the run cannot advance (an edge shrinking
    to zero that no T1 can remove).
    """



@kernel
def _move(pos, force, dt, inv_zeta, rate):
    for v in prange(pos.shape[0]):
        pos[v, 0] += dt * (force[v, 0] * inv_zeta + rate * pos[v, 1])
        pos[v, 1] += dt * force[v, 1] * inv_zeta


_OK, _INVERTED, _NONFINITE, _STALLED = 0, 1, 2, 3


@kernel
def _advance(
    mesh, lx, ly, targets, rule, work, strain, time, t_end, rate, frequency, zeta, dt_tilde,
    dt_fixed, dt_max, max_steps, pass_id,
):  # fmt: skip
    steps = 0
    n_t1 = 0
    inv_zeta = 1.0 / zeta
    pos = mesh.pos
    while time < t_end and steps < max_steps:
        offset = (strain * ly) % lx
        lmin, fmax, amin, done, pass_id = relax_topology(
            mesh, lx, ly, offset, targets, rule, work, pass_id
        )
        n_t1 += done
        if not np.isfinite(fmax):
            return strain, time, steps, n_t1, pass_id, _NONFINITE
        if amin <= 0.0:
            return strain, time, steps, n_t1, pass_id, _INVERTED
        if dt_fixed > 0.0:
            dt = dt_fixed
        elif fmax > 0.0:
            dt = min(dt_tilde * lmin / fmax, dt_max)
        else:
            dt = dt_max
        last = time + dt >= t_end
        if last:
            dt = t_end - time
        elif dt < MIN_STEP and dt_fixed == 0.0:
            return strain, time, steps, n_t1, pass_id, _STALLED
        gd = rate * np.cos(frequency * (time + 0.5 * dt)) if frequency > 0.0 else rate
        _move(pos, work.force, dt, inv_zeta, gd)
        strain += gd * dt
        time = t_end if last else time + dt
        wrap_positions(pos, lx, ly, (strain * ly) % lx)
        steps += 1
    return strain, time, steps, n_t1, pass_id, _OK


@kernel
def _advance_adaptive(
    mesh, lx, ly, targets, rule, work, strain, time, t_end, rate, frequency, zeta, tol, dt,
    move_fraction, max_steps, pass_id, x0, v0,
):  # fmt: skip
    steps = 0
    n_t1 = 0
    inv_zeta = 1.0 / zeta
    pos = mesh.pos
    force = work.force
    nv = pos.shape[0]
    lmin, fmax, amin = compute_forces(mesh, lx, ly, (strain * ly) % lx, targets, work)
    rejected = False
    while time < t_end and steps < max_steps:
        offset = (strain * ly) % lx
        lmin, fmax, amin, done, pass_id = resolve_t1(
            mesh, lx, ly, offset, targets, rule, work, pass_id, lmin, fmax, amin
        )
        n_t1 += done
        if not np.isfinite(fmax):
            return strain, time, steps, n_t1, pass_id, dt, _NONFINITE
        if amin <= 0.0:
            return strain, time, steps, n_t1, pass_id, dt, _INVERTED
        gd0 = rate * np.cos(frequency * time) if frequency > 0.0 else rate
        for v in range(nv):
            x0[v, 0] = pos[v, 0]
            x0[v, 1] = pos[v, 1]
            v0[v, 0] = force[v, 0] * inv_zeta + gd0 * pos[v, 1]
            v0[v, 1] = force[v, 1] * inv_zeta
        dt = min(dt, shrink_cap(mesh, lx, ly, offset, force, inv_zeta, gd0, move_fraction))
        while True:
            last = time + dt >= t_end
            h = t_end - time if last else dt
            if not last and h < MIN_STEP:
                return strain, time, steps, n_t1, pass_id, dt, _STALLED
            if frequency > 0.0:  # the box strain exactly; the vertices to the error estimate
                gd1 = rate * np.cos(frequency * (time + h))
                strain1 = strain + rate / frequency * (
                    np.sin(frequency * (time + h)) - np.sin(frequency * time)
                )
            else:
                gd1 = rate
                strain1 = strain + rate * h
            for v in range(nv):  # Euler step
                pos[v, 0] = x0[v, 0] + h * v0[v, 0]
                pos[v, 1] = x0[v, 1] + h * v0[v, 1]
            offset1 = (strain1 * ly) % lx
            # forces on the wrapped positions, exactly as a resumed or re-entered run sees them
            wrap_positions(pos, lx, ly, offset1)
            lmin, fmax, amin = compute_forces(mesh, lx, ly, offset1, targets, work)
            err2 = 0.0
            if np.isfinite(fmax) and amin > 0.0:
                for v in range(nv):  # Heun - Euler: h/2 |v(x1) - v(x0)|, y1 unwrapped
                    y1 = x0[v, 1] + h * v0[v, 1]
                    ex = 0.5 * h * (force[v, 0] * inv_zeta + gd1 * y1 - v0[v, 0])
                    ey = 0.5 * h * (force[v, 1] * inv_zeta - v0[v, 1])
                    err2 = max(err2, ex * ex + ey * ey)
                err = np.sqrt(err2)
            else:
                err = np.inf
            if err <= tol:  # accept: the forces at the new positions are already known
                if not last or h >= dt:
                    grow = 2.0 if err == 0.0 else min(2.0, 0.9 * np.sqrt(tol / err))
                    dt *= min(grow, 1.0) if rejected else grow  # no growth right after a retry
                rejected = False
                strain = strain1
                time = t_end if last else time + h
                steps += 1
                break
            work.counters[1] += 1  # a rejected step
            rejected = True
            for v in range(nv):
                pos[v, 0] = x0[v, 0]
                pos[v, 1] = x0[v, 1]
            dt = h * (0.2 if not np.isfinite(err) else max(0.2, 0.9 * np.sqrt(tol / err)))
    return strain, time, steps, n_t1, pass_id, dt, _OK


def advance(
    system: System,
    time: float,
    t_end: float,
    rate: float,
    max_steps: int = 2**62,
    frequency: float = 0.0,
) -> tuple[float, int, int]:
    """Integrate from ``time`` to ``t_end`` (or for ``max_steps`` steps) at shear rate ``rate``.

    Parameters
    ----------
    system : System
        Updated in place (positions, topology, ``tissue.strain``).
    time, t_end : float
        Current and target time.
    rate : float
        Shear rate ``gd`` (1/time), or its amplitude when ``frequency > 0``.
    max_steps : int
        Stop after this many steps even if ``t_end`` is not reached.
    frequency : float
        Angular frequency of a harmonic rate ``rate cos(frequency t)``; 0 for a constant rate.

    Returns
    -------
    time : float
        Time reached (``t_end`` unless ``max_steps`` ran out first).
    steps, n_t1 : int
        Steps taken and T1 transitions performed.

    Raises
    ------
    BoxTooSmallError
        If the run failed with a cell stretched across half the periodic box.
    CellInversionError
        If a cell area became non-positive.
    NonFiniteStateError
        If a force became NaN or infinite (the time and strain are in the message).
    StepStallError
        If the step fell below :data:`MIN_STEP` (the run cannot advance).
    """
    t, p = system.tissue, system.parameters
    if p.scheme == "paper" or p.dt is not None:
        strain, time, steps, n_t1, system.pass_id, status = _advance(
            system.mesh, t.box[0], t.box[1], system.targets, system.rule, system.work,
            t.strain, time, t_end, rate, frequency, p.zeta, p.dt_tilde,
            0.0 if p.dt is None else p.dt, p.dt_max, max_steps, system.pass_id,
        )  # fmt: skip
    elif p.scheme == "rkc":
        (
            strain, time, steps, n_t1, system.pass_id, system.dt_next, system.rho,
            system.rho_age, status,
        ) = advance_rkc(
            system.mesh, t.box[0], t.box[1], system.targets, system.rule, system.work,
            t.strain, time, t_end, rate, frequency, p.zeta, p.position_tol, system.dt_next,
            system.rho, system.rho_age, p.move_fraction, max_steps, system.pass_id,
            system.rkc_scratch(),
        )  # fmt: skip
    else:
        x0, v0 = system.scratch()
        strain, time, steps, n_t1, system.pass_id, system.dt_next, status = _advance_adaptive(
            system.mesh, t.box[0], t.box[1], system.targets, system.rule, system.work,
            t.strain, time, t_end, rate, frequency, p.zeta, p.position_tol, system.dt_next,
            p.move_fraction, max_steps, system.pass_id, x0, v0,
        )  # fmt: skip
    t.strain = strain
    if status in (_STALLED, _NONFINITE):  # named so if a cell spanning half the box explains it
        check_box(t, time)
    if status == _INVERTED:
        spanning = unclosed_cells(t)
        also = (f"; cell(s) {', '.join(map(str, spanning[:5]))} now span half the periodic box"
                f" (a step too large, or a tissue too small for this strain)"
                if spanning.size else "")
        raise CellInversionError(
            f"a cell inverted at t = {time:.6g} (strain {strain:.6g}); use a smaller dt_tilde or "
            f"dt{also}"
        )
    if status == _NONFINITE:
        raise NonFiniteStateError(
            f"non-finite vertex forces (NaN or inf) at t = {time:.6g} (strain {strain:.6g})"
        )
    if status == _STALLED:
        raise StepStallError(
            f"the time step fell below {MIN_STEP:g} at t = {time:.6g} (strain {strain:.6g}): "
            f"the configuration cannot be advanced (a cell or an edge collapsing that no T1 "
            f"resolves); use more cells or another seed"
        )
    return time, int(steps), int(n_t1)
