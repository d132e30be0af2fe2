"""FIRE energy minimisation (Bitzek et al., PRL 97, 170201 (2006)) with T1 transitions.

Minimises ``E`` over the vertex positions at fixed box and fixed Lees-Edwards strain.  Edges
shorter than ``l_c`` undergo T1s during the descent (the FIRE velocities are then reset).  A step
that would invert a cell is undone and retried with half the time step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import kernel
from .box import SHEAR
from .dynamics import NonFiniteStateError
from .geometry import wrap_positions
from .system import System
from .t1 import relax_topology

__all__ = ["FireResult", "minimize", "affine_shear"]

_N_MIN = 5
_F_INC = 1.1
_F_DEC = 0.5
_ALPHA0 = 0.1
_F_ALPHA = 0.99


@dataclass(frozen=True)
class FireResult:
    """Outcome of :func:`minimize`.

    Attributes
    ----------
    converged : bool
        Whether ``F_max < ftol`` was reached.
    steps : int
        FIRE iterations taken.
    n_t1 : int
        T1 transitions performed during the descent.
    max_force : float
        Largest vertex force at the end.
    """

    converged: bool
    steps: int
    n_t1: int
    max_force: float


@kernel
def _fire(
    mesh, box, targets, rule, work, ftol, etol, max_steps, dt0, dt_max, max_move,
    pass_id,
):  # fmt: skip
    pos = mesh.pos
    force = work.force
    area = work.area
    perimeter = work.perimeter
    area0 = targets.area0
    perimeter0 = targets.perimeter0
    k_area = targets.k_area
    k_perimeter = targets.k_perimeter
    nv = pos.shape[0]
    vel = np.zeros((nv, 2))
    saved = pos.copy()
    dt = dt0
    alpha = _ALPHA0
    n_pos = 0
    n_t1 = 0
    fmax = np.inf
    for step in range(max_steps):
        lmin, fmax, amin, done, pass_id = relax_topology(
            mesh, box, targets, rule, work, pass_id
        )
        if not np.isfinite(fmax):
            return False, step, n_t1, fmax, pass_id
        if amin <= 0.0:  # undo the last move and retry more gently
            pos[:] = saved
            vel[:] = 0.0
            dt *= 0.5
            n_pos = 0
            continue
        if done > 0:
            n_t1 += done
            vel[:] = 0.0
            n_pos = 0
            alpha = _ALPHA0
        if fmax < ftol:
            return True, step, n_t1, fmax, pass_id
        if etol > 0.0:
            e = 0.0
            for c in range(area.shape[0]):
                da = area[c] - area0[c]
                dp = perimeter[c] - perimeter0[c]
                e += k_area * da * da + k_perimeter * dp * dp
            if 0.5 * e < etol * area.shape[0]:
                return True, step, n_t1, fmax, pass_id
        power = 0.0
        vnorm2 = 0.0
        fnorm2 = 0.0
        for v in range(nv):
            power += force[v, 0] * vel[v, 0] + force[v, 1] * vel[v, 1]
            vnorm2 += vel[v, 0] * vel[v, 0] + vel[v, 1] * vel[v, 1]
            fnorm2 += force[v, 0] * force[v, 0] + force[v, 1] * force[v, 1]
        if power > 0.0:
            mix = alpha * np.sqrt(vnorm2 / fnorm2)
            for v in range(nv):
                vel[v, 0] = (1.0 - alpha) * vel[v, 0] + mix * force[v, 0]
                vel[v, 1] = (1.0 - alpha) * vel[v, 1] + mix * force[v, 1]
            if n_pos > _N_MIN:
                dt = min(dt * _F_INC, dt_max)
                alpha *= _F_ALPHA
            n_pos += 1
        else:
            dt *= _F_DEC
            alpha = _ALPHA0
            n_pos = 0
            vel[:] = 0.0
        step_max2 = 0.0
        for v in range(nv):
            vel[v, 0] += dt * force[v, 0]
            vel[v, 1] += dt * force[v, 1]
            d2 = vel[v, 0] * vel[v, 0] + vel[v, 1] * vel[v, 1]
            if d2 > step_max2:
                step_max2 = d2
        # no vertex moves more than max_move, nor a quarter of the shortest edge (so an edge
        # can only shrink below l_c, and be T1-rotated, never pass through zero length)
        limit = min(max_move, 0.25 * lmin)
        scale = dt
        if dt * np.sqrt(step_max2) > limit:
            scale = limit / np.sqrt(step_max2)
        saved[:] = pos
        for v in range(nv):
            pos[v, 0] += scale * vel[v, 0]
            pos[v, 1] += scale * vel[v, 1]
        wrap_positions(pos, box)
    return False, max_steps, n_t1, fmax, pass_id


def minimize(
    system: System,
    ftol: float = 1e-8,
    etol: float = 0.0,
    max_steps: int = 200_000,
    dt0: float = 0.01,
    dt_max: float = 0.1,
    max_move: float = 0.02,
) -> FireResult:
    """Relax ``system`` in place to a local energy minimum at its current strain.

    Parameters
    ----------
    system : System
        Updated in place.
    ftol : float
        Convergence criterion on the largest vertex force (force units).
    etol : float
        Also converged once the energy per cell is below ``etol`` (a zero-energy ground
        state of a compatible tiling, ``p0`` above the transition); 0 disables it.
    max_steps : int
        Iteration limit.
    dt0, dt_max : float
        Initial and largest FIRE time step (unit mass).
    max_move : float
        Largest displacement of any vertex in one iteration (length units); it is further
        limited to a quarter of the shortest edge.
    """
    t = system.tissue
    converged, steps, n_t1, fmax, system.pass_id = _fire(
        system.mesh, t.cell, system.targets, system.rule, system.work,
        ftol, etol, max_steps, dt0, dt_max, max_move, system.pass_id,
    )  # fmt: skip
    if not np.isfinite(fmax):
        raise NonFiniteStateError(
            f"non-finite vertex forces (NaN or inf) during FIRE at strain {t.strain:.6g}"
        )
    return FireResult(bool(converged), int(steps), int(n_t1), float(fmax))


def affine_shear(system: System, dgamma: float) -> None:
    """Apply the affine simple shear ``x -> x + dgamma y`` and advance the strain, in place.

    Raises
    ------
    ValueError
        If the tissue's box is not a simple-shear (Lees-Edwards) box.
    """
    t = system.tissue
    if t.lattice.kind != SHEAR:
        raise ValueError(f"affine_shear needs a simple-shear box, the tissue's lattice is "
                         f"{t.lattice!r}")
    t.positions[:, 0] += dgamma * t.positions[:, 1]
    t.strain += dgamma
    wrap_positions(t.positions, t.cell)
