"""The explicit Euler steps: the paper's (``scheme="paper"``, or a fixed ``dt``) and the
error-controlled Heun-Euler one (``scheme="adaptive"``); see
:mod:`~rheoframe.models.vertex.dynamics` for the schemes and
:mod:`~rheoframe.models.vertex.stepping` for the step kernels' interface.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._jit import kernel
from .box import affine, cell_at
from .energy import compute_forces
from .geometry import step_cap, wrap_positions
from .stepping import MIN_STEP, OK, STALLED, land, start_step

__all__ = ["step_paper", "step_adaptive"]


@kernel
def _move(pos, force, dt, inv_zeta, rate, lat):
    for v in prange(pos.shape[0]):
        ux, uy = affine(lat, pos[v, 0], pos[v, 1])
        pos[v, 0] += dt * (force[v, 0] * inv_zeta + rate * ux)
        pos[v, 1] += dt * force[v, 1] * inv_zeta + dt * rate * uy


@kernel
def step_paper(
    mesh, lat, targets, rule, work, options, strain, time, t_end, rate, frequency, lmin,
    fmax, amin, control, scratch,
):  # fmt: skip
    """One explicit Euler step of ``min(dt_tilde l_min / F_max, dt_max)`` (or ``dt_fixed``),
    the rate taken at the middle of the step for the vertices and the box strain.
    """
    dt_fixed = options.dt_fixed
    if dt_fixed > 0.0:
        dt = dt_fixed
    elif fmax > 0.0:
        dt = min(options.dt_tilde * lmin / fmax, options.dt_max)
    else:
        dt = options.dt_max
    dt, last = land(time, dt, t_end)
    if not last and dt < MIN_STEP and dt_fixed == 0.0:
        return strain, time, lmin, fmax, amin, STALLED
    gd = rate * np.cos(frequency * (time + 0.5 * dt)) if frequency > 0.0 else rate
    _move(mesh.pos, work.force, dt, 1.0 / options.zeta, gd, lat)
    strain += gd * dt
    box = cell_at(lat, strain)
    wrap_positions(mesh.pos, box)
    lmin, fmax, amin = compute_forces(mesh, box, targets, work)
    return strain, t_end if last else time + dt, lmin, fmax, amin, OK


@kernel
def step_adaptive(
    mesh, lat, targets, rule, work, options, strain, time, t_end, rate, frequency, lmin,
    fmax, amin, control, scratch,
):  # fmt: skip
    """One accepted Heun-Euler-controlled Euler step (retried until its error is below
    ``tol``); ``control[0]`` is the step tried first and, on return, the next one.
    """
    inv_zeta = 1.0 / options.zeta
    tol = options.tol
    pos = mesh.pos
    force = work.force
    nv = pos.shape[0]
    x0, v0 = scratch[0], scratch[1]
    gd0 = rate * np.cos(frequency * time) if frequency > 0.0 else rate
    start_step(pos, force, inv_zeta, gd0, lat, x0, v0)
    cap = step_cap(mesh, lat, strain, force, inv_zeta, gd0,
                   options.move_fraction, 0.0)  # fmt: skip
    dt = min(control[0], cap)
    rejected = False
    while True:
        h, last = land(time, dt, t_end)
        if not last and h < MIN_STEP:
            control[0] = dt
            return strain, time, lmin, fmax, amin, STALLED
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
        box1 = cell_at(lat, strain1)
        # forces on the wrapped positions, exactly as a resumed or re-entered run sees them
        wrap_positions(pos, box1)
        lmin, fmax, amin = compute_forces(mesh, box1, targets, work)
        err2 = 0.0
        if np.isfinite(fmax) and amin > 0.0:
            for v in range(nv):  # Heun - Euler: h/2 |v(x1) - v(x0)|, x1 unwrapped
                ux, uy = affine(lat, x0[v, 0] + h * v0[v, 0], x0[v, 1] + h * v0[v, 1])
                ex = 0.5 * h * (force[v, 0] * inv_zeta + gd1 * ux - v0[v, 0])
                ey = 0.5 * h * (force[v, 1] * inv_zeta + gd1 * uy - v0[v, 1])
                err2 = max(err2, ex * ex + ey * ey)
            err = np.sqrt(err2)
        else:
            err = np.inf
        if err <= tol:  # accept: the forces at the new positions are already known
            if not last or h >= dt:
                grow = 2.0 if err == 0.0 else min(2.0, 0.9 * np.sqrt(tol / err))
                dt *= min(grow, 1.0) if rejected else grow  # no growth right after a retry
            control[0] = dt
            return strain1, t_end if last else time + h, lmin, fmax, amin, OK
        work.counters[1] += 1  # a rejected step
        rejected = True
        for v in range(nv):
            pos[v, 0] = x0[v, 0]
            pos[v, 1] = x0[v, 1]
        dt = h * (0.2 if not np.isfinite(err) else max(0.2, 0.9 * np.sqrt(tol / err)))
