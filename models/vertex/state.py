"""The bundles the compiled kernels take: mesh, per-cell targets, T1 rule, work arrays and
the time stepper's options.

Named tuples (numba passes them to compiled code by value; their arrays are shared, so the
kernels update them in place).  :class:`~rheoframe.models.vertex.system.System` builds them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Mesh", "Targets", "T1Rule", "Work", "Stepping"]


class Mesh(NamedTuple):
    """Vertex positions and topology tables (see :mod:`~rheoframe.models.vertex.tiling`)."""

    pos: np.ndarray
    cell_vertices: np.ndarray
    cell_sides: np.ndarray
    vertex_neighbors: np.ndarray
    vertex_cells: np.ndarray


class Targets(NamedTuple):
    """Per-cell targets ``A0_c``, ``P0_c`` (N_c,) and the moduli ``kA``, ``kP``."""

    area0: np.ndarray
    perimeter0: np.ndarray
    k_area: float
    k_perimeter: float


class T1Rule(NamedTuple):
    """When and how an edge is flipped.

    Attributes
    ----------
    l_c : float
        An edge shorter than this is a T1 candidate.
    l_new : float
        Length of the edge created by a T1 (``> l_c``: the gap is the hysteresis).
    energy_check : bool
        Keep a T1 only if it lowers the energy of the four cells involved.
    l_force : float
        A candidate shorter than this is flipped whatever the energy (the trivalent tables
        cannot hold the four-fold vertex it is turning into); ``0 <= l_force < l_c``.
    """

    l_c: float
    l_new: float
    energy_check: bool
    l_force: float


class Work(NamedTuple):
    """Arrays the kernels fill: areas, perimeters (N_c,), forces (N_v, 2), shortest edge per
    vertex (N_v,), T1 stamps (N_c,) and counters ``[T1s refused by the energy check, steps
    rejected by the error control, force evaluations, spectral-radius estimates, multirate
    steps accepted with a substepped patch, force evaluations of the spectral-radius
    estimates]``.
    """

    area: np.ndarray
    perimeter: np.ndarray
    force: np.ndarray
    shortest: np.ndarray
    stamp: np.ndarray
    counters: np.ndarray


class Stepping(NamedTuple):
    """The time stepper's options (see :class:`~rheoframe.models.vertex.VertexParameters`).

    Attributes
    ----------
    zeta : float
        Vertex drag coefficient.
    tol : float
        Local position error allowed per error-controlled step (length units).
    move_fraction : float
        Largest fraction of its length an edge may lose in one error-controlled step.
    dt_tilde, dt_max : float
        The paper's step ``min(dt_tilde l_min / F_max, dt_max)``.
    dt_fixed : float
        Fixed explicit Euler step, or 0 for none.
    """

    zeta: float
    tol: float
    move_fraction: float
    dt_tilde: float
    dt_max: float
    dt_fixed: float
