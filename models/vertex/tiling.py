"""Periodic tilings and their trivalent, fixed-degree topology.

A :class:`Tissue` is the complete configuration of a vertex model: wrapped vertex positions,
the topology tables, the periodic box (a lattice the flow deforms,
:mod:`~rheoframe.models.vertex.box`) and the accumulated strain.

Topology layout (all ``int64``):

``cell_vertices`` (N_c, MAX_SIDES)
    Vertices of each cell in counter-clockwise order, padded with ``-1``.
``cell_sides`` (N_c,)
    Number of sides ``nu_c`` of each cell.
``vertex_neighbors`` (N_v, 3)
    The three neighbours of each vertex, counter-clockwise around it.
``vertex_cells`` (N_v, 3)
    ``vertex_cells[v, k]`` is the cell lying between ``vertex_neighbors[v, k]`` and
    ``vertex_neighbors[v, (k + 1) % 3]``.  In that cell ``v`` comes after
    ``vertex_neighbors[v, (k + 1) % 3]`` and before ``vertex_neighbors[v, k]``.

On the torus ``N_v = 2 N_c`` and the number of edges is ``3 N_c``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import Voronoi, cKDTree

from .box import Lattice, cell_at, lees_edwards
from .geometry import wrap_positions

__all__ = [
    "MAX_SIDES",
    "TISSUE_ARRAYS",
    "Tissue",
    "random_tiling",
    "hexagonal_tiling",
    "voronoi_tiling",
    "check_topology",
    "rotated",
]

MAX_SIDES = 20
"""Largest number of sides a cell may have; a T1 that would exceed it is refused."""

TISSUE_ARRAYS = (
    "positions",
    "cell_vertices",
    "cell_sides",
    "vertex_neighbors",
    "vertex_cells",
    "box",
    "cell_types",
)
"""The array fields of a :class:`Tissue` (all of them but ``strain``)."""


@dataclass(eq=False)
class Tissue:
    """A vertex-model configuration (mutable arrays, updated in place by the kernels).

    Attributes
    ----------
    positions : ndarray, shape (N_v, 2)
        Vertex positions wrapped into the primary cell of the box (``[0, L_x) x [0, L_y)``
        under Lees-Edwards), in length units.
    cell_vertices, cell_sides, vertex_neighbors, vertex_cells : ndarray of int64
        Topology tables, see the module docstring.
    box : ndarray, shape (2,)
        Box side lengths ``(L_x, L_y)`` at strain 0 (before a Kraynik-Reinelt box is turned to
        its angle); ``L_x L_y`` is the box area at every strain.
    cell_types : ndarray of int64, shape (N_c,)
        Cell type index (0 or 1 for the bidisperse tiling).
    strain : float
        Accumulated strain of the flow: shear strain ``gamma`` (the Lees-Edwards offset is
        ``gamma L_y mod L_x``) or Hencky strain.
    lattice : Lattice
        The box's reference lattice and the flow pattern that deforms it; default (None) the
        Lees-Edwards box of ``box``.
    """

    positions: np.ndarray
    cell_vertices: np.ndarray
    cell_sides: np.ndarray
    vertex_neighbors: np.ndarray
    vertex_cells: np.ndarray
    box: np.ndarray
    cell_types: np.ndarray
    strain: float = 0.0
    lattice: Lattice | None = None

    def __post_init__(self) -> None:
        if self.lattice is None:
            self.lattice = lees_edwards(*self.box)

    @property
    def n_cells(self) -> int:
        """Number of cells ``N_c``."""
        return int(self.cell_sides.shape[0])

    @property
    def n_vertices(self) -> int:
        """Number of vertices ``N_v`` (``2 N_c`` on the torus)."""
        return int(self.positions.shape[0])

    @property
    def box_area(self) -> float:
        """``L_x L_y``, in length units squared."""
        return float(self.box[0] * self.box[1])

    @property
    def offset(self) -> float:
        """Lees-Edwards offset ``gamma L_y mod L_x``: an image one box up is shifted by it in x."""
        return float(np.mod(self.strain * self.box[1], self.box[0]))

    @property
    def cell(self) -> tuple:
        """The box at the current strain, as the kernels take it (an 8-tuple,
        :mod:`~rheoframe.models.vertex.box`).
        """
        return cell_at(self.lattice, self.strain)

    def copy(self) -> Tissue:
        """A deep copy (independent arrays)."""
        return replace(self, **{name: getattr(self, name).copy() for name in TISSUE_ARRAYS})

    def n_edges(self) -> int:
        """Number of distinct edges (each vertex has 3, each edge two ends)."""
        return int(self.vertex_neighbors.size // 2)


def _wrap(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Wrap into ``[0, L)`` componentwise, mapping round-off images of ``L`` to 0."""
    out = np.mod(points, box)
    out[out >= box] = 0.0
    return out


def _vertex_tables(cell_vertices: np.ndarray, cell_sides: np.ndarray, n_vertices: int):
    """Build the counter-clockwise ``vertex_neighbors`` and ``vertex_cells`` tables.

    In cell ``c`` a vertex ``v`` with predecessor ``p`` and successor ``q`` sees the cell
    between its neighbours ``q`` and ``p`` (counter-clockwise around ``v``).
    """
    n_cells = cell_sides.shape[0]
    slots = np.arange(cell_vertices.shape[1])
    valid = slots[None, :] < cell_sides[:, None]
    cells = np.broadcast_to(np.arange(n_cells)[:, None], cell_vertices.shape)[valid]
    k = np.broadcast_to(slots[None, :], cell_vertices.shape)[valid]
    sides = np.broadcast_to(cell_sides[:, None], cell_vertices.shape)[valid]
    v = cell_vertices[valid]
    nxt = cell_vertices[cells, (k + 1) % sides]
    prv = cell_vertices[cells, (k - 1) % sides]
    counts = np.bincount(v, minlength=n_vertices)
    if v.size != 3 * n_vertices or np.any(counts != 3):
        raise ValueError("tiling is not trivalent: every vertex must belong to exactly 3 cells")
    order = np.argsort(v, kind="stable")
    q = nxt[order].reshape(n_vertices, 3)
    c = cells[order].reshape(n_vertices, 3)
    p = prv[order].reshape(n_vertices, 3)
    # entry 0 first; the next entry is the one whose successor q equals the current p
    second = np.where(q[:, 1] == p[:, 0], 1, 2)
    third = 3 - second
    rows = np.arange(n_vertices)
    idx = np.stack([np.zeros(n_vertices, dtype=np.int64), second, third], axis=1)
    q = q[rows[:, None], idx]
    c = c[rows[:, None], idx]
    p = p[rows[:, None], idx]
    if np.any(q[:, 1] != p[:, 0]) or np.any(q[:, 2] != p[:, 1]) or np.any(q[:, 0] != p[:, 2]):
        raise ValueError("inconsistent cell orientation: cells must all be counter-clockwise")
    return q.astype(np.int64), c.astype(np.int64)


def _periodic_voronoi(points: np.ndarray, box: np.ndarray):
    """Voronoi (scipy) of ``points`` and their 8 periodic images; regions of the originals."""
    shifts = [(0, 0)] + [(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0)]
    images = np.concatenate([points + np.array(s) * box for s in shifts])
    vor = Voronoi(images)
    regions = [vor.regions[vor.point_region[c]] for c in range(points.shape[0])]
    if any(-1 in r or len(r) < 3 for r in regions):
        raise ValueError("Voronoi region unbounded: too few cells for a periodic tiling")
    return vor, regions


def _lloyd_step(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Move every seed to the centroid of its periodic Voronoi cell."""
    vor, regions = _periodic_voronoi(points, box)
    out = np.empty_like(points)
    for c, region in enumerate(regions):
        x, y = vor.vertices[region].T
        cross = x * np.roll(y, -1) - np.roll(x, -1) * y
        area = 0.5 * cross.sum()
        out[c] = [
            np.sum((x + np.roll(x, -1)) * cross) / (6 * area),
            np.sum((y + np.roll(y, -1)) * cross) / (6 * area),
        ]
    return _wrap(out, box)


def voronoi_tiling(
    points: np.ndarray, box: tuple[float, float], cell_types: np.ndarray | None = None
) -> Tissue:
    """Periodic Voronoi tiling of ``points`` in a box, as a trivalent :class:`Tissue`.

    Parameters
    ----------
    points : ndarray, shape (N_c, 2)
        Cell seed points inside the box.
    box : (float, float)
        Box side lengths ``(L_x, L_y)``.
    cell_types : ndarray of int, shape (N_c,), optional
        Cell type per cell (default all 0).

    Raises
    ------
    ValueError
        If the tiling is not trivalent (degenerate seeds) or too small to be periodic.
    """
    box = np.asarray(box, dtype=float)
    points = _wrap(np.asarray(points, dtype=float), box)
    n = points.shape[0]
    vor, regions = _periodic_voronoi(points, box)
    used = np.unique(np.concatenate(regions))
    wrapped = _wrap(vor.vertices[used], box)
    tree = cKDTree(wrapped, boxsize=box)
    scale = np.sqrt(box[0] * box[1] / n)
    pairs = tree.query_pairs(r=1e-9 * scale, output_type="ndarray")
    label = np.arange(used.size)
    # images of one periodic vertex are mutual pairs: relabel each to its smallest index
    for i, j in sorted(map(tuple, pairs), key=lambda ij: max(ij)):
        label[max(i, j)] = label[min(i, j)]
    uniq, compact = np.unique(label, return_inverse=True)
    vertex_of = dict(zip(used.tolist(), compact.tolist(), strict=True))
    positions = np.zeros((uniq.size, 2))
    positions[compact] = wrapped
    sides = np.array([len(r) for r in regions], dtype=np.int64)
    if sides.max() > MAX_SIDES:
        raise ValueError(f"a cell has more than MAX_SIDES={MAX_SIDES} sides")
    cell_vertices = -np.ones((n, MAX_SIDES), dtype=np.int64)
    for c, region in enumerate(regions):
        xy = vor.vertices[region]
        signed = np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
        ids = [vertex_of[r] for r in region]
        cell_vertices[c, : len(ids)] = ids if signed > 0 else ids[::-1]
    if positions.shape[0] != 2 * n:
        raise ValueError(
            f"tiling has {positions.shape[0]} vertices, expected 2 N_c = {2 * n} (degenerate seeds)"
        )
    neighbors, vcells = _vertex_tables(cell_vertices, sides, positions.shape[0])
    types = np.zeros(n, dtype=np.int64) if cell_types is None else np.asarray(cell_types)
    return Tissue(positions, cell_vertices, sides, neighbors, vcells, box, types.astype(np.int64))


def random_tiling(
    n_cells: int, seed: int, area_per_cell: float = 1.2, lloyd_steps: int = 2
) -> Tissue:
    """Periodic Voronoi tiling of random seeds, with random 50:50 cell types.

    The seeds are uniform random points moved ``lloyd_steps`` times to the centroids of their
    Voronoi cells (Lloyd's algorithm).  This keeps the tiling disordered but removes the tiny
    cells of a Poisson-Voronoi tiling, which under a large target perimeter (``P_c << P0_c``)
    can collapse into zero-area slivers during relaxation.

    Parameters
    ----------
    n_cells : int
        Number of cells ``N_c`` (>= 16).
    seed : int
        Seed of the random generator (seed points and type assignment).
    area_per_cell : float
        Box area per cell; the box is square with ``L^2 = area_per_cell N_c``.
    lloyd_steps : int
        Number of Lloyd iterations applied to the random seeds (0 for Poisson-Voronoi).
    """
    rng = np.random.default_rng(seed)
    side = np.sqrt(area_per_cell * n_cells)
    box = np.array([side, side])
    points = rng.uniform(0.0, side, size=(n_cells, 2))
    for _ in range(lloyd_steps):
        points = _lloyd_step(points, box)
    types = rng.permutation(np.arange(n_cells) % 2)
    return voronoi_tiling(points, (side, side), types)


def hexagonal_tiling(nx: int, ny: int, cell_area: float = 1.0) -> Tissue:
    """Regular hexagons (pointy-top) of area ``cell_area`` in an ``nx`` by ``ny`` periodic box.

    ``ny`` must be even.  The box is ``(nx sqrt(3) a, 1.5 ny a)`` with side
    ``a = sqrt(2 cell_area / (3 sqrt 3))``, so its area is ``nx ny cell_area``.
    """
    if ny % 2 or nx < 3 or ny < 4:
        raise ValueError(f"need nx >= 3 and even ny >= 4, got nx={nx}, ny={ny}")
    a = np.sqrt(2.0 * cell_area / (3.0 * np.sqrt(3.0)))
    d = np.sqrt(3.0) * a
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    points = np.stack([(i + 0.5 * (j % 2) + 0.25) * d, (j + 0.5) * 1.5 * a], axis=-1)
    return voronoi_tiling(points.reshape(-1, 2), (nx * d, ny * 1.5 * a))


def rotated(tissue: Tissue, angle: float, lattice: Lattice) -> Tissue:
    """A copy of ``tissue`` turned by ``angle`` (radians, counter-clockwise) into the box
    ``lattice``, which must be its box's lattice turned by the same angle; the positions are
    wrapped into the new box's primary cell.
    """
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, -s], [s, c]])
    old = np.array([[tissue.lattice.h00, tissue.lattice.h01],
                    [tissue.lattice.h10, tissue.lattice.h11]])  # fmt: skip
    new = np.array([[lattice.h00, lattice.h01], [lattice.h10, lattice.h11]])
    if not np.allclose(turn @ old, new, rtol=1e-12, atol=1e-12 * np.abs(new).max()):
        raise ValueError(f"lattice {lattice!r} is not the box {tissue.lattice!r} turned by "
                         f"{angle:g} rad")
    out = tissue.copy()
    out.lattice = lattice
    out.positions[:] = tissue.positions @ turn.T
    wrap_positions(out.positions, out.cell)
    return out


def check_topology(tissue: Tissue) -> None:
    """Raise ``ValueError`` unless the vertex tables agree with the cell lists.

    Rebuilds the counter-clockwise neighbour and cell tables from ``cell_vertices`` and
    compares them (up to a cyclic rotation per vertex) with the stored ones; also checks
    ``N_v = 2 N_c``, ``3 N_c`` edges and at least 3 sides per cell.
    """
    if tissue.n_vertices != 2 * tissue.n_cells:
        raise ValueError(f"N_v = {tissue.n_vertices} != 2 N_c = {2 * tissue.n_cells}")
    if tissue.n_edges() != 3 * tissue.n_cells:
        raise ValueError(f"{tissue.n_edges()} edges != 3 N_c = {3 * tissue.n_cells}")
    if tissue.cell_sides.min() < 3:
        raise ValueError("a cell has fewer than 3 sides")
    neighbors, cells = _vertex_tables(tissue.cell_vertices, tissue.cell_sides, tissue.n_vertices)
    for shift in range(3):
        rolled_n = np.roll(tissue.vertex_neighbors, shift, axis=1)
        rolled_c = np.roll(tissue.vertex_cells, shift, axis=1)
        match = np.all(rolled_n == neighbors, axis=1) & np.all(rolled_c == cells, axis=1)
        neighbors = np.where(match[:, None], -1, neighbors)
    if np.any(neighbors >= 0):
        bad = np.flatnonzero(neighbors[:, 0] >= 0)
        raise ValueError(f"vertex tables disagree with the cell lists at vertices {bad[:10]}")
