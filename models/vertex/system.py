"""A tissue bound to its parameters, with the bundles and scratch arrays the kernels take."""

from __future__ import annotations

import numpy as np

from .energy import compute_forces, energy
from .parameters import VertexParameters
from .state import Mesh, T1Rule, Targets, Work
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
    targets : Targets
        Target areas ``A0_c`` and perimeters ``P0_c`` (N_c,), ``kA`` and ``kP``.
    rule : T1Rule
        The T1 rule (threshold, new edge length, energy check).
    work : Work
        Areas, perimeters (N_c,), forces (N_v, 2) and shortest edge per vertex (N_v,) at the
        last force evaluation; T1 stamps and counters.
    pass_id : int
        Number of T1 passes run so far (only ever compared with ``work.stamp``).
    dt_next : float
        Step the adaptive and ``rkc`` schemes try next (part of the state: checkpoints keep
        it).
    rho, rho_age : float, int
        The ``rkc`` scheme's spectral-radius estimate and the accepted steps left before it
        is re-estimated (0: at the next step); part of the state like ``dt_next``.
    """

    def __init__(self, tissue: Tissue, parameters: VertexParameters) -> None:
        self.tissue = tissue
        self.parameters = parameters
        p = parameters
        self.targets = Targets(
            p.target_areas(tissue.cell_types), p.target_perimeters(tissue.cell_types),
            p.k_area, p.k_perimeter,
        )  # fmt: skip
        self.rule = T1Rule(p.l_c, p.l_new, p.t1_rule == "energy", p.l_force)
        self.work = Work(
            np.zeros(tissue.n_cells),
            np.zeros(tissue.n_cells),
            np.zeros((tissue.n_vertices, 2)),
            np.zeros(tissue.n_vertices),
            np.zeros(tissue.n_cells, dtype=np.int64),
            np.zeros(6, dtype=np.int64),
        )
        self.pass_id = 0
        self.dt_next = parameters.dt_max
        self.rho = 0.0
        self.rho_age = 0
        self._scratch: np.ndarray | None = None

    def scratch(self) -> np.ndarray:
        """(7, N_v, 2) work arrays of the step kernels
        (:mod:`~rheoframe.models.vertex.stepping`); the last is the ``rkc`` power iteration's
        fixed pseudo-random start vector (seed 0).
        """
        shape = self.tissue.positions.shape
        if self._scratch is None or self._scratch.shape[1:] != shape:
            self._scratch = np.empty((7, *shape))
            self._scratch[6] = np.random.default_rng(0).standard_normal(shape)
        return self._scratch

    @property
    def mesh(self) -> Mesh:
        """The tissue's positions and topology tables, bundled for the kernels."""
        t = self.tissue
        return Mesh(t.positions, t.cell_vertices, t.cell_sides, t.vertex_neighbors, t.vertex_cells)

    @property
    def area0(self) -> np.ndarray:
        """Target areas ``A0_c`` (N_c,)."""
        return self.targets.area0

    @property
    def perimeter0(self) -> np.ndarray:
        """Target perimeters ``P0_c`` (N_c,)."""
        return self.targets.perimeter0

    @property
    def area(self) -> np.ndarray:
        """Cell areas (N_c,) at the last force evaluation."""
        return self.work.area

    @property
    def perimeter(self) -> np.ndarray:
        """Cell perimeters (N_c,) at the last force evaluation."""
        return self.work.perimeter

    @property
    def force(self) -> np.ndarray:
        """Vertex forces ``-dE/dx`` (N_v, 2) at the last force evaluation."""
        return self.work.force

    @property
    def stamp(self) -> np.ndarray:
        """T1 bookkeeping: pass in which each cell last changed (N_c,)."""
        return self.work.stamp

    def compute(self) -> tuple[float, float, float]:
        """Evaluate areas, perimeters and forces; returns ``(l_min, F_max, A_min)``."""
        t = self.tissue
        return compute_forces(self.mesh, t.cell, self.targets, self.work)

    def energy(self) -> float:
        """Total energy ``E`` of the current configuration (recomputes the geometry)."""
        self.compute()
        t = self.targets
        return energy(self.area, self.perimeter, t.area0, t.perimeter0, t.k_area, t.k_perimeter)
