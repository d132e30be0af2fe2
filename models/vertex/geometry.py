"""Geometry in the deformed periodic box: minimum images, areas, perimeters, shapes.

Every quantity is built from edge vectors only.  The edge vector from vertex ``i`` to
vertex ``j`` is the minimum image of ``x_j - x_i`` in the box (the 8-tuple of
:mod:`~rheoframe.models.vertex.box`; under Lees-Edwards an image one box up, ``y + L_y``,
sits at ``x + offset`` with ``offset = gamma L_y mod L_x``).  Edges must be shorter than half
the box's width, which any physical tiling satisfies.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._jit import kernel
from .box import affine, cell_at, width

__all__ = [
    "min_image",
    "wrap_positions",
    "cell_areas_perimeters",
    "cell_shapes",
    "step_cap",
    "LAND",
    "unclosed_cells",
]


#: A step landing a shrinking edge on a T1 threshold ``l`` brings it to ``(1 - LAND) l``.
LAND = 1e-3


@njit(cache=True, inline="always")
def min_image(dx: float, dy: float, box):
    """Minimum image of a separation ``(dx, dy)`` in ``box``; returns ``(dx, dy)``.

    ``round(b2 . d)`` times ``a2`` off, then ``round(c1 . d)`` times ``a1``
    (:mod:`~rheoframe.models.vertex.box`).
    """
    a1x, a1y, a2x, a2y, b2x, b2y, c1x, c1y = box
    n = np.floor(dx * b2x + dy * b2y + 0.5)
    dy -= n * a2y
    dx -= n * a2x
    m = np.floor(dx * c1x + dy * c1y + 0.5)
    dx -= m * a1x
    dy -= m * a1y
    return dx, dy


def unclosed_cells(tissue) -> np.ndarray:
    """Cells whose polygon, built from minimum-image edge vectors, does not close.

    A cell stretched across half the periodic box (a small tissue at a large strain) has an
    edge whose minimum image is the wrong one, so its edge vectors no longer sum to zero and
    its area, perimeter and forces are wrong.

    Parameters
    ----------
    tissue : Tissue
        The configuration (positions, cell tables, box, strain).

    Returns
    -------
    ndarray of int64
        Indices of the cells whose edge vectors sum to more than ``1e-9 L`` (``L`` the
        box's width, :func:`~rheoframe.models.vertex.box.width`); empty for a sound
        configuration.
    """
    a1x, a1y, a2x, a2y, b2x, b2y, c1x, c1y = cell_at(tissue.lattice, tissue.strain)
    sides = tissue.cell_sides
    k = np.arange(tissue.cell_vertices.shape[1])
    used = k[None, :] < sides[:, None]
    nxt = np.where(k[None, :] + 1 < sides[:, None], k[None, :] + 1, 0)
    start = tissue.positions[tissue.cell_vertices]
    end = tissue.positions[np.take_along_axis(tissue.cell_vertices, nxt, axis=1)]
    with np.errstate(invalid="ignore"):      # non-finite positions: reported elsewhere
        d = np.where(used[..., None], end - start, 0.0)
        n = np.floor(d[..., 0] * b2x + d[..., 1] * b2y + 0.5)
        d[..., 0] -= n * a2x
        d[..., 1] -= n * a2y
        m = np.floor(d[..., 0] * c1x + d[..., 1] * c1y + 0.5)
        d[..., 0] -= m * a1x
        d[..., 1] -= m * a1y
        d = np.where(used[..., None], d, 0.0)
        gap = np.hypot(*d.sum(axis=1).T)
        return np.flatnonzero(gap > 1e-9 * width(tissue.lattice, tissue.strain))


@njit(cache=True, inline="always")
def wrapped(x: float, y: float, box):
    """The image of ``(x, y)`` in the primary cell ``0 <= b2 . r < 1``, ``0 <= c1 . r < 1``
    (the rectangle ``[0, L_x) x [0, L_y)`` of a Lees-Edwards box, shifting x by the offset
    per y image).
    """
    a1x, a1y, a2x, a2y, b2x, b2y, c1x, c1y = box
    if a1y == 0.0 and b2x == 0.0:  # Lees-Edwards (and an unstrained rectangle)
        lx, ly = a1x, a2y
        n = np.floor(y / ly)
        y = y - n * ly
        x = x - n * a2x
        x -= np.floor(x / lx) * lx
        if x >= lx:
            x -= lx
        if y >= ly:
            y -= ly
        return x, y
    n = np.floor(x * b2x + y * b2y)
    x -= n * a2x
    y -= n * a2y
    m = np.floor(x * c1x + y * c1y)
    x -= m * a1x
    y -= m * a1y
    if x * c1x + y * c1y >= 1.0:
        x -= a1x
        y -= a1y
    return x, y


@kernel
def wrap_positions(pos: np.ndarray, box) -> None:
    """Wrap ``pos`` (N_v, 2) into the primary cell of ``box`` in place (:func:`wrapped`)."""
    for v in prange(pos.shape[0]):
        pos[v, 0], pos[v, 1] = wrapped(pos[v, 0], pos[v, 1], box)


@njit(cache=True, inline="always")
def cell_edge(pos, cell_vertices, c, k, n, box):
    """Edge vector ``(dx, dy)`` from the ``k``-th vertex of cell ``c`` (of ``n``) to the next."""
    a = cell_vertices[c, k]
    b = cell_vertices[c, k + 1] if k + 1 < n else cell_vertices[c, 0]
    return min_image(pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], box)


@kernel
def cell_areas_perimeters(
    pos: np.ndarray,
    cell_vertices: np.ndarray,
    cell_sides: np.ndarray,
    box: tuple,
    area: np.ndarray,
    perimeter: np.ndarray,
) -> None:
    """Fill ``area`` and ``perimeter`` (both (N_c,)) from the edge vectors of each cell.

    The cell is unwrapped by chaining its edge vectors from its first vertex; the area is
    the shoelace sum (positive for counter-clockwise cells).
    """
    for c in prange(cell_sides.shape[0]):
        n = cell_sides[c]
        rx = 0.0
        ry = 0.0
        a = 0.0
        p = 0.0
        for k in range(n):
            dx, dy = cell_edge(pos, cell_vertices, c, k, n, box)
            a += rx * dy - dx * ry
            p += np.sqrt(dx * dx + dy * dy)
            rx += dx
            ry += dy
        area[c] = 0.5 * a
        perimeter[c] = p


@kernel
def cell_shapes(
    pos: np.ndarray,
    cell_vertices: np.ndarray,
    cell_sides: np.ndarray,
    box: tuple,
    area: np.ndarray,
    perimeter: np.ndarray,
    sums: np.ndarray,
) -> None:
    """Fill ``area``, ``perimeter`` (N_c,) as :func:`cell_areas_perimeters` does and the edge
    sums ``sums[c] = M^c_ij = sum_{e in c} l_i l_j / |l|`` (N_c, 2, 2).

    The paper's shape tensor is ``sigma^c = M^c / nu_c``; ``trace M^c = P_c``.
    """
    cell_areas_perimeters(pos, cell_vertices, cell_sides, box, area, perimeter)
    for c in prange(cell_sides.shape[0]):
        n = cell_sides[c]
        mxx = 0.0
        mxy = 0.0
        myy = 0.0
        for k in range(n):
            dx, dy = cell_edge(pos, cell_vertices, c, k, n, box)
            inv = 1.0 / np.sqrt(dx * dx + dy * dy)
            mxx += dx * dx * inv
            mxy += dx * dy * inv
            myy += dy * dy * inv
        sums[c, 0, 0] = mxx
        sums[c, 0, 1] = mxy
        sums[c, 1, 0] = mxy
        sums[c, 1, 1] = myy


@kernel
def step_cap(mesh, lat, strain, force, inv_zeta, gd, fraction, l_land):
    """Largest step, to first order in the edges' rates ``dl/dt``, in which no edge loses
    more than ``fraction`` of its length (``fraction l / (-dl/dt)`` over the shrinking
    edges) and, if ``l_land > 0``, no shrinking edge longer than ``l_land`` passes below
    ``(1 - LAND) l_land`` (its T1 check comes just after it crosses ``l_land``).
    """
    pos = mesh.pos
    neighbors = mesh.vertex_neighbors
    box = cell_at(lat, strain)
    cap = np.inf
    target = (1.0 - LAND) * l_land
    for a in range(pos.shape[0]):
        for k in range(3):
            b = neighbors[a, k]
            if b < a:
                continue
            ex, ey = min_image(pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], box)
            l2 = ex * ex + ey * ey
            # dl/dt l = e . (v_b - v_a), the affine part of v_b - v_a being gd L e / rate
            ux, uy = affine(lat, ex, ey)
            rate = (
                ex * ((force[b, 0] - force[a, 0]) * inv_zeta + gd * ux)
                + ey * ((force[b, 1] - force[a, 1]) * inv_zeta + gd * uy)
            )
            if rate < 0.0:
                cap = min(cap, -fraction * l2 / rate)
                if l_land > 0.0 and l2 > l_land * l_land:
                    length = np.sqrt(l2)
                    cap = min(cap, (length - target) * length / -rate)
    return cap
