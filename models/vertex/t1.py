"""T1 neighbour exchanges on the trivalent tables.

An edge ``a -> b`` shorter than ``l_c`` is rotated by 90 degrees about its midpoint and given
the length ``l_new > l_c``.  Around ``a`` (counter-clockwise from ``b``) the neighbours are
``b, a1, a2`` and the cells ``T`` (between ``b`` and ``a1``), ``L`` and ``B``; around ``b``
(from ``a``) they are ``a, b1, b2`` with cells ``B, R, T``.  Cells ``T`` and ``B`` share the
edge and lose a side; ``L`` and ``R`` become neighbours and gain one.  Afterwards ``a`` joins
``b, b2, a1`` (cells ``R, T, L``) and ``b`` joins ``a, a2, b1`` (cells ``L, B, R``).

A T1 is refused when ``T`` or ``B`` would drop below 3 sides, ``L`` or ``R`` would exceed
``MAX_SIDES``, the four cells are not distinct, a cell already changed in this pass
(at most one T1 per cell per pass), or the new configuration would leave one of the four
cells with a non-positive area (it is then undone).

With the energy check (:class:`~rheoframe.models.vertex.state.T1Rule`, the default) a T1 is
also undone unless it lowers the energy of the four cells, ``E_after < E_before``, the new
edge at ``l_new`` against the short edge as it is.  A four-fold vertex whose both resolutions
are contractile then stays unflipped instead of flipping back and forth ("ping-pong"); the
flip back of a fresh edge needs it to shrink from ``l_new`` to below ``l_c`` (hysteresis) and to
lower the energy again.  An edge shorter than ``l_force`` is flipped regardless (the trivalent
tables cannot hold the four-fold vertex, and a vanishing edge would stall the adaptive step).

:func:`resolve_t1` is the T1 -> force block at the start of every time step (the stepping
loop already holds the current forces); :func:`relax_topology` puts the force evaluation
before it, for FIRE.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._jit import kernel
from .energy import compute_forces
from .geometry import min_image, wrapped
from .state import Mesh, T1Rule, Targets, Work
from .tiling import MAX_SIDES

__all__ = ["t1_pass", "resolve_t1", "relax_topology"]


@njit(cache=True)
def _slot(row: np.ndarray, value: int) -> int:
    for k in range(row.shape[0]):
        if row[k] == value:
            return k
    return -1


@njit(cache=True)
def _remove(cell_vertices: np.ndarray, cell_sides: np.ndarray, c: int, v: int) -> None:
    n = cell_sides[c]
    k = _slot(cell_vertices[c, :n], v)
    for i in range(k, n - 1):
        cell_vertices[c, i] = cell_vertices[c, i + 1]
    cell_vertices[c, n - 1] = -1
    cell_sides[c] = n - 1


@njit(cache=True)
def _insert_before(
    cell_vertices: np.ndarray, cell_sides: np.ndarray, c: int, new: int, before: int
) -> None:
    n = cell_sides[c]
    k = _slot(cell_vertices[c, :n], before)
    for i in range(n, k, -1):
        cell_vertices[c, i] = cell_vertices[c, i - 1]
    cell_vertices[c, k] = new
    cell_sides[c] = n + 1


@njit(cache=True)
def _cell_energy(pos, cell_vertices, cell_sides, c, box, targets) -> tuple:
    """``(A_c, E_c)``: area and energy ``1/2 [kA (A - A0)^2 + kP (P - P0)^2]`` of cell ``c``."""
    n = cell_sides[c]
    prev = cell_vertices[c, 0]
    rx = 0.0
    ry = 0.0
    a = 0.0
    p = 0.0
    for k in range(n):
        nxt = cell_vertices[c, (k + 1) % n]
        dx, dy = min_image(pos[nxt, 0] - pos[prev, 0], pos[nxt, 1] - pos[prev, 1], box)
        a += rx * dy - dx * ry
        p += np.sqrt(dx * dx + dy * dy)
        rx += dx
        ry += dy
        prev = nxt
    a *= 0.5
    da = a - targets.area0[c]
    dp = p - targets.perimeter0[c]
    return a, 0.5 * (targets.k_area * da * da + targets.k_perimeter * dp * dp)


@njit(cache=True)
def _place(pos, v, x, y, box) -> None:
    pos[v, 0], pos[v, 1] = wrapped(x, y, box)


@njit(cache=True)
def t1_pass(
    mesh: Mesh,
    box: tuple,
    targets: Targets,
    rule: T1Rule,
    stamp: np.ndarray,
    pass_id: int,
    counters: np.ndarray,
    shortest: np.ndarray,
) -> int:
    """One T1 pass over all edges, in place; returns the number of T1s performed.

    ``stamp`` (N_c,) int64 records the last pass in which each cell took part in a T1;
    ``pass_id`` must increase from pass to pass.  ``counters[0]`` is incremented for every
    T1 undone by the energy check.  Only vertices whose shortest edge ``shortest`` (N_v,) was
    below ``l_c`` at the last force evaluation are scanned (an edge that a flip in this pass
    shortens is caught by the next pass).
    """
    pos = mesh.pos
    cell_vertices = mesh.cell_vertices
    cell_sides = mesh.cell_sides
    vertex_neighbors = mesh.vertex_neighbors
    vertex_cells = mesh.vertex_cells
    l_c = rule.l_c
    l_new = rule.l_new
    count = 0
    for a in range(pos.shape[0]):
        if shortest[a] >= l_c:
            continue
        for j in range(3):
            b = vertex_neighbors[a, j]
            if b < a:
                continue
            dx, dy = min_image(pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], box)
            length = np.sqrt(dx * dx + dy * dy)
            if length >= l_c:
                continue
            i = _slot(vertex_neighbors[b], a)
            a1 = vertex_neighbors[a, (j + 1) % 3]
            a2 = vertex_neighbors[a, (j + 2) % 3]
            b1 = vertex_neighbors[b, (i + 1) % 3]
            b2 = vertex_neighbors[b, (i + 2) % 3]
            top = vertex_cells[a, j]
            left = vertex_cells[a, (j + 1) % 3]
            bottom = vertex_cells[a, (j + 2) % 3]
            right = vertex_cells[b, (i + 1) % 3]
            if vertex_cells[b, i] != bottom or vertex_cells[b, (i + 2) % 3] != top:
                continue
            if top == bottom or top == left or top == right:
                continue
            if bottom == left or bottom == right or left == right:
                continue
            if cell_sides[top] <= 3 or cell_sides[bottom] <= 3:
                continue
            if cell_sides[left] >= MAX_SIDES or cell_sides[right] >= MAX_SIDES:
                continue
            if (
                stamp[top] == pass_id
                or stamp[bottom] == pass_id
                or stamp[left] == pass_id
                or stamp[right] == pass_id
            ):
                continue
            # keep what an undo needs
            old_a = pos[a].copy()
            old_b = pos[b].copy()
            old_vn = vertex_neighbors[a].copy(), vertex_neighbors[b].copy()
            old_vc = vertex_cells[a].copy(), vertex_cells[b].copy()
            old_a2 = vertex_neighbors[a2].copy()
            old_b2 = vertex_neighbors[b2].copy()
            cells = np.array([top, bottom, left, right])
            e_before = 0.0
            for c in cells:
                e_before += _cell_energy(
                    pos, cell_vertices, cell_sides, c, box, targets
                )[1]
            old_cv = np.empty((4, cell_vertices.shape[1]), dtype=cell_vertices.dtype)
            old_cs = np.empty(4, dtype=cell_sides.dtype)
            for k in range(4):
                old_cv[k] = cell_vertices[cells[k]]
                old_cs[k] = cell_sides[cells[k]]
            # new geometry: the edge turned by +90 degrees about its midpoint
            mx = pos[a, 0] + 0.5 * dx
            my = pos[a, 1] + 0.5 * dy
            if length > 0.0:
                px = -dy / length
                py = dx / length
            else:
                px = 0.0
                py = 1.0
            _place(pos, a, mx + 0.5 * l_new * px, my + 0.5 * l_new * py, box)
            _place(pos, b, mx - 0.5 * l_new * px, my - 0.5 * l_new * py, box)
            # new topology
            vertex_neighbors[a, 0] = b
            vertex_neighbors[a, 1] = b2
            vertex_neighbors[a, 2] = a1
            vertex_cells[a, 0] = right
            vertex_cells[a, 1] = top
            vertex_cells[a, 2] = left
            vertex_neighbors[b, 0] = a
            vertex_neighbors[b, 1] = a2
            vertex_neighbors[b, 2] = b1
            vertex_cells[b, 0] = left
            vertex_cells[b, 1] = bottom
            vertex_cells[b, 2] = right
            vertex_neighbors[a2, _slot(vertex_neighbors[a2], a)] = b
            vertex_neighbors[b2, _slot(vertex_neighbors[b2], b)] = a
            _remove(cell_vertices, cell_sides, top, b)
            _remove(cell_vertices, cell_sides, bottom, a)
            _insert_before(cell_vertices, cell_sides, left, b, a)
            _insert_before(cell_vertices, cell_sides, right, a, b)
            ok = True
            e_after = 0.0
            for c in cells:
                area, e_cell = _cell_energy(
                    pos, cell_vertices, cell_sides, c, box, targets
                )
                e_after += e_cell
                if area <= 0.0:
                    ok = False
            if ok and rule.energy_check and length >= rule.l_force and e_after >= e_before:
                ok = False
                counters[0] += 1
            if not ok:
                pos[a] = old_a
                pos[b] = old_b
                vertex_neighbors[a] = old_vn[0]
                vertex_neighbors[b] = old_vn[1]
                vertex_cells[a] = old_vc[0]
                vertex_cells[b] = old_vc[1]
                vertex_neighbors[a2] = old_a2
                vertex_neighbors[b2] = old_b2
                for k in range(4):
                    cell_vertices[cells[k]] = old_cv[k]
                    cell_sides[cells[k]] = old_cs[k]
                continue
            for k in range(4):
                stamp[cells[k]] = pass_id
            count += 1
            break  # the neighbours of a have changed: move on to the next vertex
    return count


@kernel
def resolve_t1(
    mesh: Mesh,
    box: tuple,
    targets: Targets,
    rule: T1Rule,
    work: Work,
    pass_id: int,
    lmin: float,
    fmax: float,
    amin: float,
):
    """Given current forces (``l_min, F_max, A_min``), a T1 pass if an edge is below ``l_c``,
    then the forces again if a T1 happened; returns ``(l_min, F_max, A_min, n_t1, pass_id)``.

    No T1 is tried on a configuration with an inverted cell or non-finite forces: the caller
    handles those first.
    """
    n_t1 = 0
    if lmin < rule.l_c and amin > 0.0 and np.isfinite(fmax):
        pass_id += 1
        n_t1 = t1_pass(
            mesh, box, targets, rule, work.stamp, pass_id, work.counters, work.shortest
        )
        if n_t1 > 0:
            lmin, fmax, amin = compute_forces(mesh, box, targets, work)
    return lmin, fmax, amin, n_t1, pass_id


@kernel
def relax_topology(
    mesh: Mesh,
    box: tuple,
    targets: Targets,
    rule: T1Rule,
    work: Work,
    pass_id: int,
):
    """Forces, then :func:`resolve_t1`: the force -> T1 -> force block of a FIRE step.

    Returns ``(l_min, F_max, A_min, n_t1, pass_id)`` for the final configuration (see
    :func:`~rheoframe.models.vertex.energy.compute_forces`).
    """
    lmin, fmax, amin = compute_forces(mesh, box, targets, work)
    return resolve_t1(mesh, box, targets, rule, work, pass_id, lmin, fmax, amin)
