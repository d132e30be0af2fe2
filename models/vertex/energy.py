"""Vertex-model energy and its analytic forces.

``E = 1/2 sum_c [kA (A_c - A0_c)^2 + kP (P_c - P0_c)^2]`` (energy units ``kA x length^4``
with ``kA = kP = 1``).  With the cell pressure ``Pi_c = kA (A_c - A0_c)`` and tension
``T_c = kP (P_c - P0_c)`` the force on vertex ``v`` is gathered over its three cells:

``F_v = sum_k [ -Pi_k dA_k/dx_v + T_k (u_k + u_{k+1}) ]``

where ``u_k`` is the unit vector from ``v`` to its ``k``-th neighbour and cell ``k`` lies
between neighbours ``k`` and ``k + 1``; ``dA_k/dx_v = 1/2 (e_k,y - e_{k+1},y, e_{k+1},x - e_k,x)``
with ``e_k`` the edge vector to neighbour ``k``.  Each vertex writes only its own force: no
write races, and the loop is a ``prange``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._jit import kernel
from .geometry import cell_areas_perimeters, min_image
from .state import Mesh, Targets, Work

__all__ = ["energy", "vertex_force", "vertex_forces", "compute_forces"]


def energy(
    area: np.ndarray,
    perimeter: np.ndarray,
    area0: np.ndarray,
    perimeter0: np.ndarray,
    k_area: float,
    k_perimeter: float,
) -> float:
    """Total energy ``E`` from per-cell areas, perimeters and their targets (all (N_c,))."""
    return float(
        0.5 * np.sum(k_area * (area - area0) ** 2 + k_perimeter * (perimeter - perimeter0) ** 2)
    )


@njit(cache=True, inline="always")
def vertex_force(pos, vertex_neighbors, vertex_cells, v, box, pressure, tension):
    """``(F_x, F_y, l_min)``: the force on vertex ``v`` and its shortest edge."""
    xv = pos[v, 0]
    yv = pos[v, 1]
    n0 = vertex_neighbors[v, 0]
    n1 = vertex_neighbors[v, 1]
    n2 = vertex_neighbors[v, 2]
    e0x, e0y = min_image(pos[n0, 0] - xv, pos[n0, 1] - yv, box)
    e1x, e1y = min_image(pos[n1, 0] - xv, pos[n1, 1] - yv, box)
    e2x, e2y = min_image(pos[n2, 0] - xv, pos[n2, 1] - yv, box)
    l0 = np.sqrt(e0x * e0x + e0y * e0y)
    l1 = np.sqrt(e1x * e1x + e1y * e1y)
    l2 = np.sqrt(e2x * e2x + e2y * e2y)
    u0x = e0x / l0
    u0y = e0y / l0
    u1x = e1x / l1
    u1y = e1y / l1
    u2x = e2x / l2
    u2y = e2y / l2
    c0 = vertex_cells[v, 0]
    c1 = vertex_cells[v, 1]
    c2 = vertex_cells[v, 2]
    p0 = 0.5 * pressure[c0]
    p1 = 0.5 * pressure[c1]
    p2 = 0.5 * pressure[c2]
    t0 = tension[c0]
    t1 = tension[c1]
    t2 = tension[c2]
    fx = (
        -p0 * (e0y - e1y)
        - p1 * (e1y - e2y)
        - p2 * (e2y - e0y)
        + t0 * (u0x + u1x)
        + t1 * (u1x + u2x)
        + t2 * (u2x + u0x)
    )
    fy = (
        -p0 * (e1x - e0x)
        - p1 * (e2x - e1x)
        - p2 * (e0x - e2x)
        + t0 * (u0y + u1y)
        + t1 * (u1y + u2y)
        + t2 * (u2y + u0y)
    )
    return fx, fy, min(l0, min(l1, l2))


@kernel
def vertex_forces(
    mesh: Mesh,
    box: tuple,
    pressure: np.ndarray,
    tension: np.ndarray,
    force: np.ndarray,
    shortest: np.ndarray,
) -> None:
    """Fill ``force`` (N_v, 2) and each vertex's shortest edge ``shortest`` (N_v,)."""
    pos = mesh.pos
    for v in prange(pos.shape[0]):
        force[v, 0], force[v, 1], shortest[v] = vertex_force(
            pos, mesh.vertex_neighbors, mesh.vertex_cells, v, box, pressure, tension
        )


@kernel
def compute_forces(mesh: Mesh, box: tuple, targets: Targets, work: Work):
    """Areas, perimeters and forces in place; returns ``(l_min, F_max, A_min)``.

    ``l_min`` is the shortest edge, ``F_max`` the largest force magnitude and ``A_min`` the
    smallest cell area (a non-positive value means a cell has inverted); all three are NaN if
    a force is not finite (NaN or infinite positions).  Counts itself in
    ``work.counters[2]``.
    """
    area, perimeter, force, shortest = work.area, work.perimeter, work.force, work.shortest
    work.counters[2] += 1
    cell_areas_perimeters(
        mesh.pos, mesh.cell_vertices, mesh.cell_sides, box, area, perimeter
    )
    pressure = targets.k_area * (area - targets.area0)
    tension = targets.k_perimeter * (perimeter - targets.perimeter0)
    vertex_forces(mesh, box, pressure, tension, force, shortest)
    f2max = 0.0
    lmin = np.inf
    for v in range(force.shape[0]):
        f2 = force[v, 0] * force[v, 0] + force[v, 1] * force[v, 1]
        if not np.isfinite(f2):
            return np.nan, np.nan, np.nan
        if f2 > f2max:
            f2max = f2
        if shortest[v] < lmin:
            lmin = shortest[v]
    return lmin, np.sqrt(f2max), area.min()
