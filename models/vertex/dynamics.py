"""Overdamped vertex dynamics under simple shear with Lees-Edwards boundaries.

``dx_n/dt = F_n / zeta + gd(t) y_n x_hat``, explicit Euler, with the paper's adaptive step
``dt = dt_tilde l_min / F_max`` (capped at ``dt_max``) or a fixed step.  Every step evaluates
the forces, runs a T1 pass when an edge is shorter than ``l_c`` (re-evaluating the forces if a
T1 happened), checks that no cell has inverted, moves the vertices, advances the strain and
re-wraps.  The rate is constant, or harmonic ``gd(t) = rate cos(frequency t)``, evaluated at
the middle of each step for both the vertices and the box strain (so they stay consistent).
The whole loop is compiled; it stops exactly at ``t_end``.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._jit import kernel
from .energy import compute_forces
from .geometry import wrap_positions
from .system import System
from .t1 import t1_pass

__all__ = ["advance", "CellInversionError"]


class CellInversionError(RuntimeError):
    """A cell area became non-positive: the step was too large for the configuration."""


@kernel
def _move(pos, force, dt, inv_zeta, rate):
    for v in prange(pos.shape[0]):
        pos[v, 0] += dt * (force[v, 0] * inv_zeta + rate * pos[v, 1])
        pos[v, 1] += dt * force[v, 1] * inv_zeta


@kernel
def _advance(
    pos,
    cell_vertices,
    cell_sides,
    vertex_neighbors,
    vertex_cells,
    lx,
    ly,
    strain,
    time,
    t_end,
    rate,
    frequency,
    area0,
    perimeter0,
    k_area,
    k_perimeter,
    zeta,
    l_c,
    l_new,
    dt_tilde,
    dt_fixed,
    dt_max,
    max_steps,
    stamp,
    pass_id,
    area,
    perimeter,
    force,
    shortest,
):
    steps = 0
    n_t1 = 0
    inv_zeta = 1.0 / zeta
    while time < t_end and steps < max_steps:
        offset = (strain * ly) % lx
        lmin, fmax, amin = compute_forces(
            pos, cell_vertices, cell_sides, vertex_neighbors, vertex_cells, lx, ly, offset,
            area0, perimeter0, k_area, k_perimeter, area, perimeter, force, shortest,
        )  # fmt: skip
        if lmin < l_c:
            pass_id += 1
            done = t1_pass(
                pos, cell_vertices, cell_sides, vertex_neighbors, vertex_cells, lx, ly, offset,
                l_c, l_new, stamp, pass_id,
            )  # fmt: skip
            if done > 0:
                n_t1 += done
                lmin, fmax, amin = compute_forces(
                    pos, cell_vertices, cell_sides, vertex_neighbors, vertex_cells, lx, ly,
                    offset, area0, perimeter0, k_area, k_perimeter, area, perimeter, force,
                    shortest,
                )  # fmt: skip
        if amin <= 0.0:
            return strain, time, steps, n_t1, pass_id, False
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
        _move(pos, force, dt, inv_zeta, gd)
        strain += gd * dt
        time = t_end if last else time + dt
        wrap_positions(pos, lx, ly, (strain * ly) % lx)
        steps += 1
    return strain, time, steps, n_t1, pass_id, True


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
    """
    t, p = system.tissue, system.parameters
    strain, time, steps, n_t1, system.pass_id, ok = _advance(
        t.positions, t.cell_vertices, t.cell_sides, t.vertex_neighbors, t.vertex_cells,
        t.box[0], t.box[1], t.strain, time, t_end, rate, frequency, system.area0,
        system.perimeter0,
        p.k_area, p.k_perimeter, p.zeta, p.l_c, p.l_new, p.dt_tilde,
        0.0 if p.dt is None else p.dt, p.dt_max, max_steps, system.stamp, system.pass_id,
        system.area, system.perimeter, system.force, system.shortest,
    )  # fmt: skip
    t.strain = strain
    if not ok:
        raise CellInversionError(
            f"a cell inverted at t = {time:.6g} (strain {strain:.6g}); use a smaller dt_tilde or dt"
        )
    return time, int(steps), int(n_t1)
