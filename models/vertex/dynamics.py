"""Overdamped vertex dynamics under simple shear with Lees-Edwards boundaries.

``dx_n/dt = F_n / zeta + gd(t) y_n x_hat``.  Two schemes (``VertexParameters.scheme``):

``"paper"``
    Explicit Euler with the paper's step ``dt = dt_tilde l_min / F_max`` (capped at
    ``dt_max``) or a fixed step ``dt``.  The rate is evaluated at the middle of each step for
    both the vertices and the box strain (so they stay consistent).
``"adaptive"`` (default)
    Error-controlled Heun-Euler pair (orders 2 and 1) on the vertex positions: the Euler
    predictor and the Heun corrector differ by the local error estimate
    ``max_n |dt/2 (v_n(x + dt v) - v_n(x))|``, kept below ``position_tol`` (length units); the
    Heun solution is propagated and the next step is ``dt 0.9 sqrt(tol / err)`` (at most 5x
    larger).  A step is also capped so that no vertex moves by more than ``max_move`` relative
    to the affine flow (``dt (F_max / zeta + |gd| sqrt(A0)) <= max_move``, a quarter of ``l_c``
    by default), so that an edge cannot pass through zero length between two T1 checks.  The
    box strain advances exactly (``rate / w [sin w t]`` for a harmonic rate); the vertices' affine
    motion is part of the error estimate.  The step no longer shrinks with the single shortest
    edge of the tissue.

In both, every step starts with the forces and a T1 pass when an edge is shorter than ``l_c``
(:func:`~rheoframe.models.vertex.t1.relax_topology`: T1s at step boundaries) and checks that
no cell has inverted and that every force is finite.  The whole loop is compiled; it stops
exactly at ``t_end``.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._jit import kernel
from .energy import compute_forces
from .geometry import wrap_positions
from .system import System
from .t1 import relax_topology

__all__ = ["advance", "CellInversionError", "NonFiniteStateError"]


class CellInversionError(RuntimeError):
    """A cell area became non-positive: the step was too large for the configuration."""


class NonFiniteStateError(FloatingPointError):
    """Vertex positions or forces became NaN or infinite."""


@kernel
def _move(pos, force, dt, inv_zeta, rate):
    for v in prange(pos.shape[0]):
        pos[v, 0] += dt * (force[v, 0] * inv_zeta + rate * pos[v, 1])
        pos[v, 1] += dt * force[v, 1] * inv_zeta


_OK, _INVERTED, _NONFINITE = 0, 1, 2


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
    max_move, max_steps, pass_id, x0, v0,
):  # fmt: skip
    steps = 0
    n_t1 = 0
    inv_zeta = 1.0 / zeta
    pos = mesh.pos
    force = work.force
    nv = pos.shape[0]
    while time < t_end and steps < max_steps:
        lmin, fmax, amin, done, pass_id = relax_topology(
            mesh, lx, ly, (strain * ly) % lx, targets, rule, work, pass_id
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
        dt = min(dt, max_move / (fmax * inv_zeta + abs(rate)))
        while True:
            last = time + dt >= t_end
            h = t_end - time if last else dt
            gd1 = rate * np.cos(frequency * (time + h)) if frequency > 0.0 else rate
            if frequency > 0.0:  # the box strain exactly; the vertices to the error estimate
                strain1 = strain + rate / frequency * (
                    np.sin(frequency * (time + h)) - np.sin(frequency * time)
                )
            else:
                strain1 = strain + rate * h
            for v in range(nv):  # Euler predictor, unwrapped (forces are image-independent)
                pos[v, 0] = x0[v, 0] + h * v0[v, 0]
                pos[v, 1] = x0[v, 1] + h * v0[v, 1]
            lmin1, fmax1, amin1 = compute_forces(mesh, lx, ly, (strain1 * ly) % lx, targets, work)
            err2 = 0.0
            if np.isfinite(fmax1) and amin1 > 0.0:
                for v in range(nv):  # Heun corrector and the error estimate
                    v1x = force[v, 0] * inv_zeta + gd1 * pos[v, 1]
                    v1y = force[v, 1] * inv_zeta
                    ex = 0.5 * h * (v1x - v0[v, 0])
                    ey = 0.5 * h * (v1y - v0[v, 1])
                    e2 = ex * ex + ey * ey
                    if e2 > err2:
                        err2 = e2
                    pos[v, 0] = x0[v, 0] + 0.5 * h * (v0[v, 0] + v1x)
                    pos[v, 1] = x0[v, 1] + 0.5 * h * (v0[v, 1] + v1y)
                err = np.sqrt(err2)
            else:
                err = np.inf
            if err <= tol:
                grow = 5.0 if err == 0.0 else min(5.0, 0.9 * np.sqrt(tol / err))
                if not last or h >= dt:
                    dt = dt * grow
                strain = strain1
                time = t_end if last else time + h
                wrap_positions(pos, lx, ly, (strain * ly) % lx)
                steps += 1
                break
            for v in range(nv):
                pos[v, 0] = x0[v, 0]
                pos[v, 1] = x0[v, 1]
            shrink = 0.2 if not np.isfinite(err) else max(0.2, 0.9 * np.sqrt(tol / err))
            dt = h * shrink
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
    CellInversionError
        If a cell area became non-positive.
    NonFiniteStateError
        If a force became NaN or infinite (the time and strain are in the message).
    """
    t, p = system.tissue, system.parameters
    if p.scheme == "paper" or p.dt is not None:
        strain, time, steps, n_t1, system.pass_id, status = _advance(
            system.mesh, t.box[0], t.box[1], system.targets, system.rule, system.work,
            t.strain, time, t_end, rate, frequency, p.zeta, p.dt_tilde,
            0.0 if p.dt is None else p.dt, p.dt_max, max_steps, system.pass_id,
        )  # fmt: skip
    else:
        x0, v0 = system.scratch()
        strain, time, steps, n_t1, system.pass_id, system.dt_next, status = _advance_adaptive(
            system.mesh, t.box[0], t.box[1], system.targets, system.rule, system.work,
            t.strain, time, t_end, rate, frequency, p.zeta, p.position_tol, system.dt_next,
            p.max_move, max_steps, system.pass_id, x0, v0,
        )  # fmt: skip
    t.strain = strain
    if status == _INVERTED:
        raise CellInversionError(
            f"a cell inverted at t = {time:.6g} (strain {strain:.6g}); use a smaller dt_tilde or dt"
        )
    if status == _NONFINITE:
        raise NonFiniteStateError(
            f"non-finite vertex forces (NaN or inf) at t = {time:.6g} (strain {strain:.6g})"
        )
    return time, int(steps), int(n_t1)
