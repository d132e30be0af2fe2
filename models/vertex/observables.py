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

Orientation normalisations (:data:`ORIENTATIONS`): the cell shape tensor ``M^c / n_c`` with

- ``"paper"``: ``n_c = nu_c``, the number of sides, exactly as the paper writes it
  (``trace = P_c / nu_c``, about 0.65);
- ``"edge_sum"``: ``n_c = 1``, the bare edge sum (``trace = P_c``);
- ``"shape_index"``: ``n_c = sqrt(A_c)``, so that the trace is the cell's shape index
  ``p_c = P_c / sqrt(A_c)`` (the paper calls ``p`` the trace of the cell shape tensor).

The tissue orientation tensor is the average over cells.  The geometry (areas, perimeters,
edge sums) is walked once per output; every observable is derived from that one pass.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from ._jit import kernel
from .energy import energy
from .geometry import cell_shapes, min_image
from .system import System

__all__ = [
    "ORIENTATIONS",
    "Geometry",
    "geometry",
    "stress",
    "shape_tensor",
    "shape_index",
    "virial_stress",
    "measure",
]

ORIENTATIONS = {
    "paper": "(1/nu_c) sum_e l t t, as the paper writes it (trace P_c / nu_c)",
    "edge_sum": "sum_e l t t (trace P_c)",
    "shape_index": "(1/sqrt(A_c)) sum_e l t t (trace p_c = P_c / sqrt(A_c))",
}
"""The cell shape tensor normalisations by name (see the module docstring)."""


class Geometry(NamedTuple):
    """Per-cell geometry of one configuration: ``area``, ``perimeter`` (N_c,) and the edge sums
    ``sums`` (N_c, 2, 2), ``M^c_ij = sum_{e in c} l_i l_j / |l|``.
    """

    area: np.ndarray
    perimeter: np.ndarray
    sums: np.ndarray


def geometry(system: System) -> Geometry:
    """Walk every cell once: areas, perimeters and edge sums of the current configuration."""
    t = system.tissue
    n = t.n_cells
    out = Geometry(np.empty(n), np.empty(n), np.empty((n, 2, 2)))
    cell_shapes(t.positions, t.cell_vertices, t.cell_sides, t.cell, *out)
    return out


def _stress(system: System, g: Geometry) -> np.ndarray:
    k = system.targets
    pressure = k.k_area * (g.area - k.area0) * g.area
    tension = k.k_perimeter * (g.perimeter - k.perimeter0)
    total = np.einsum("c,cij->ij", tension, g.sums)
    total += np.sum(pressure) * np.eye(2)
    return total / system.tissue.box_area


def _normaliser(system: System, g: Geometry, orientation: str) -> np.ndarray:
    if orientation == "paper":
        return system.tissue.cell_sides.astype(float)
    if orientation == "edge_sum":
        return np.ones(system.tissue.n_cells)
    if orientation == "shape_index":
        return np.sqrt(g.area)
    raise ValueError(f"orientation must be one of {sorted(ORIENTATIONS)}, got {orientation!r}")


def stress(system: System) -> np.ndarray:
    """Stress tensor ``Sigma`` (2, 2), energy-derivative form per box area."""
    return _stress(system, geometry(system))


def shape_tensor(system: System, orientation: str = "paper") -> np.ndarray:
    """Cell shape tensors ``M^c / n_c`` (N_c, 2, 2) under the named normalisation
    (:data:`ORIENTATIONS`; ``"paper"``: ``(1/nu_c) sum_e l t t``, length units).
    """
    g = geometry(system)
    return g.sums / _normaliser(system, g, orientation)[:, None, None]


def shape_index(system: System) -> float:
    """Mean shape index ``p = mean_c P_c / sqrt(A_c)``."""
    g = geometry(system)
    return float(np.mean(g.perimeter / np.sqrt(g.area)))


@kernel
def _virial(pos, cell_vertices, cell_sides, box, pressure, tension):
    out = np.zeros((cell_sides.shape[0], 2, 2))
    for c in prange(cell_sides.shape[0]):
        n = cell_sides[c]
        r = np.zeros((n, 2))
        for k in range(1, n):
            i = cell_vertices[c, k - 1]
            j = cell_vertices[c, k]
            dx, dy = min_image(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], box)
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
    """The paper's ``(1/N) sum_n F_n x_n`` (2, 2), per vertex, from the cell-by-cell virial.

    Equals ``-(A_box/N_v) Sigma`` (a test checks it; :func:`measure` uses the identity).
    """
    t, k = system.tissue, system.targets
    g = geometry(system)
    per_cell = _virial(
        t.positions, t.cell_vertices, t.cell_sides, t.cell,
        k.k_area * (g.area - k.area0), k.k_perimeter * (g.perimeter - k.perimeter0),
    )  # fmt: skip
    return per_cell.sum(axis=0) / t.n_vertices


def measure(system: System, orientation: str = "paper") -> dict[str, np.ndarray | float]:
    """All output observables of the current configuration, from one geometry pass.

    Parameters
    ----------
    system : System
        The configuration.
    orientation : str
        Normalisation of ``orientation`` (a key of :data:`ORIENTATIONS`).

    Returns
    -------
    dict
        ``stress`` (2, 2); ``orientation`` (2, 2), the cell average of the shape tensor under
        ``orientation``, and ``orientation_<name>`` under every normalisation; ``perimeter``,
        the mean shape index; ``energy``, per cell; ``paper_stress`` (2, 2), the paper's
        ``(1/N_v) sum_n F_n x_n = -(A_box / N_v) Sigma``.
    """
    g = geometry(system)
    t, k = system.tissue, system.targets
    sig = _stress(system, g)
    out = {
        "stress": sig,
        "perimeter": float(np.mean(g.perimeter / np.sqrt(g.area))),
        "energy": energy(g.area, g.perimeter, k.area0, k.perimeter0, k.k_area, k.k_perimeter)
        / t.n_cells,
        "paper_stress": -(t.box_area / t.n_vertices) * sig,
    }
    for name in ORIENTATIONS:
        norm = _normaliser(system, g, name)
        out[f"orientation_{name}"] = np.mean(g.sums / norm[:, None, None], axis=0)
    out["orientation"] = out[f"orientation_{_check(orientation)}"]
    return out


def _check(orientation: str) -> str:
    if orientation not in ORIENTATIONS:
        raise ValueError(f"orientation must be one of {sorted(ORIENTATIONS)}, got {orientation!r}")
    return orientation
