"""A tissue bound to its parameters, with the scratch arrays the kernels fill."""

from __future__ import annotations

import numpy as np

from .energy import compute_forces, energy
from .parameters import VertexParameters
from .tiling import Tissue

__all__ = ["System"]


class System:
    """A :class:`Tissue` with its per-cell targets and reusable work arrays.

    Parameters
    ----------
    tissue : Tissue
        The configuration (updated in place by dynamics and minimisation).
    parameters : VertexParameters
        Physical and numerical parameters.

    Attributes
    ----------
    area0, perimeter0 : ndarray, shape (N_c,)
        Target areas ``A0_c`` and perimeters ``P0_c``.
    area, perimeter : ndarray, shape (N_c,)
        Cell areas and perimeters at the last force evaluation.
    force : ndarray, shape (N_v, 2)
        Vertex forces ``-dE/dx`` at the last force evaluation.
    shortest : ndarray, shape (N_v,)
        Shortest edge at each vertex at the last force evaluation.
    stamp : ndarray of int64, shape (N_c,)
        T1 bookkeeping (pass in which each cell last changed).
    pass_id : int
        Number of T1 passes run so far (only ever compared with ``stamp``).
    """

    def __init__(self, tissue: Tissue, parameters: VertexParameters) -> None:
        self.tissue = tissue
        self.parameters = parameters
        self.area0 = parameters.target_areas(tissue.cell_types)
        self.perimeter0 = parameters.target_perimeters(tissue.cell_types)
        self.area = np.zeros(tissue.n_cells)
        self.perimeter = np.zeros(tissue.n_cells)
        self.force = np.zeros((tissue.n_vertices, 2))
        self.shortest = np.zeros(tissue.n_vertices)
        self.stamp = np.zeros(tissue.n_cells, dtype=np.int64)
        self.pass_id = 0

    def compute(self) -> tuple[float, float, float]:
        """Evaluate areas, perimeters and forces; returns ``(l_min, F_max, A_min)``."""
        t, p = self.tissue, self.parameters
        return compute_forces(
            t.positions,
            t.cell_vertices,
            t.cell_sides,
            t.vertex_neighbors,
            t.vertex_cells,
            t.box[0],
            t.box[1],
            t.offset,
            self.area0,
            self.perimeter0,
            p.k_area,
            p.k_perimeter,
            self.area,
            self.perimeter,
            self.force,
            self.shortest,
        )

    def energy(self) -> float:
        """Total energy ``E`` of the current configuration (recomputes the geometry)."""
        self.compute()
        p = self.parameters
        return energy(
            self.area, self.perimeter, self.area0, self.perimeter0, p.k_area, p.k_perimeter
        )
