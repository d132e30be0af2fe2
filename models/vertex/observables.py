"""Observables of a vertex configuration, computed on demand (only at output times).

Stress (tension positive), the energy derivative with respect to an affine deformation
``x -> (I + eps) x`` per box area:

``Sigma_ij = (1/A_box) sum_c [kA (A_c - A0_c) A_c delta_ij + kP (P_c - P0_c) M^c_ij]``

with ``M^c_ij = sum_{e in c} l_i l_j / |l|``.  In simple shear ``dE/dgamma = A_box Sigma_xy``.
With the paper's cell shape tensor ``sigma^c = M^c / nu_c`` the shear part reads
``Sigma_xy = (kP / A_box) sum_c nu_c (P_c - P0_c) sigma^c_xy``.

The paper's virial form ``(1/N) sum_n F_n,i x_n,j`` (N = N_v vertices) is defined on the torus
cell by cell, ``sum_c sum_{n in c} f^c_n,i r^c_n,j`` with ``f^c_n = -dE_c/dx_n`` and ``r^c_n`` the
cell's unwrapped vertex positions (each cell's forces sum to zero, so the origin is irrelevant).
It equals ``-(A_box / N_v) Sigma_ij`` exactly: opposite sign (it is a compressive-positive virial)
and normalised per vertex, i.e. about ``-0.6 Sigma`` for the paper's tiling.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._jit import kernel
from .geometry import cell_shape_sums, min_image
from .system import System

__all__ = ["stress", "shape_tensor", "shape_index", "virial_stress", "measure"]


def _shape_sums(system: System) -> np.ndarray:
    t = system.tissue
    return cell_shape_sums(
        t.positions, t.cell_vertices, t.cell_sides, t.box[0], t.box[1], t.offset
    )


def stress(system: System) -> np.ndarray:
    """Stress tensor ``Sigma`` (2, 2), energy-derivative form per box area (recomputes geometry)."""
    system.compute()
    p, t = system.parameters, system.tissue
    pressure = p.k_area * (system.area - system.area0) * system.area
    tension = p.k_perimeter * (system.perimeter - system.perimeter0)
    total = np.einsum("c,cij->ij", tension, _shape_sums(system))
    total += np.sum(pressure) * np.eye(2)
    return total / t.box_area


def shape_tensor(system: System) -> np.ndarray:
    """Cell shape tensors ``sigma^c = (1/nu_c) sum_e l t t``, shape (N_c, 2, 2), length units."""
    return _shape_sums(system) / system.tissue.cell_sides[:, None, None]


def shape_index(system: System) -> float:
    """Mean shape index ``p = mean_c P_c / sqrt(A_c)`` (recomputes geometry)."""
    system.compute()
    return float(np.mean(system.perimeter / np.sqrt(system.area)))


@kernel
def _virial(pos, cell_vertices, cell_sides, lx, ly, offset, pressure, tension):
    out = np.zeros((cell_sides.shape[0], 2, 2))
    for c in prange(cell_sides.shape[0]):
        n = cell_sides[c]
        r = np.zeros((n, 2))
        for k in range(1, n):
            i = cell_vertices[c, k - 1]
            j = cell_vertices[c, k]
            dx, dy = min_image(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], lx, ly, offset)
            r[k, 0] = r[k - 1, 0] + dx
            r[k, 1] = r[k - 1, 1] + dy
        for k in range(n):
            nx, ny = r[(k + 1) % n]
            px, py = r[(k - 1) % n]
            ax = 0.5 * (ny - py)
            ay = 0.5 * (px - nx)
            tin = r[k] - r[(k - 1) % n]
            tout = r[(k + 1) % n] - r[k]
            tin = tin / np.sqrt(tin[0] ** 2 + tin[1] ** 2)
            tout = tout / np.sqrt(tout[0] ** 2 + tout[1] ** 2)
            fx = -pressure[c] * ax - tension[c] * (tin[0] - tout[0])
            fy = -pressure[c] * ay - tension[c] * (tin[1] - tout[1])
            out[c, 0, 0] += fx * r[k, 0]
            out[c, 0, 1] += fx * r[k, 1]
            out[c, 1, 0] += fy * r[k, 0]
            out[c, 1, 1] += fy * r[k, 1]
    return out


def virial_stress(system: System) -> np.ndarray:
    """The paper's ``(1/N) sum_n F_n x_n`` (2, 2), per vertex; equals ``-(A_box/N_v) Sigma``."""
    system.compute()
    t, p = system.tissue, system.parameters
    per_cell = _virial(
        t.positions, t.cell_vertices, t.cell_sides, t.box[0], t.box[1], t.offset,
        p.k_area * (system.area - system.area0),
        p.k_perimeter * (system.perimeter - system.perimeter0),
    )  # fmt: skip
    return per_cell.sum(axis=0) / t.n_vertices


def measure(system: System) -> dict[str, np.ndarray | float]:
    """All output observables of the current configuration.

    Returns
    -------
    dict
        ``stress`` (2, 2); ``orientation`` (2, 2), the cell-averaged shape tensor
        ``(1/N_c) sum_c sigma^c``; ``perimeter``, the mean shape index; ``energy``, per cell.
    """
    sig = stress(system)
    shapes = shape_tensor(system)
    return {
        "stress": sig,
        "orientation": shapes.mean(axis=0),
        "perimeter": float(np.mean(system.perimeter / np.sqrt(system.area))),
        "energy": system.energy() / system.tissue.n_cells,
    }
