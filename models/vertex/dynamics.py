"""Overdamped vertex dynamics under simple shear with Lees-Edwards boundaries.

``dx_n/dt = F_n / zeta + gd(t) y_n x_hat``, explicit Euler, with the paper's adaptive step
``dt = dt_tilde l_min / F_max`` (capped at ``dt_max``) or a fixed step.  Every step evaluates
the forces, runs a T1 pass when an edge is shorter than ``l_c`` (re-evaluating the forces if a
T1 happened), checks that no cell has inverted, moves the vertices, advances the strain and
re-wraps.  The rate is constant, or harmonic ``gd(t) = rate cos(frequency t)``, evaluated at
the middle of each step for both the vertices and the box strain (so they stay consistent).
The whole loop is compiled; it stops exactly at ``t_end``.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._jit import kernel
from .geometry import wrap_positions
from .system import System
from .t1 import relax_topology

__all__ = ["advance", "CellInversionError", "NonFiniteStateError"]


class CellInversionError(RuntimeError):
    """A cell area became non-positive: the step was too large for the configuration."""


class NonFiniteStateError(FloatingPointError):
    """Vertex positions or forces became NaN or infinite."""


@kernel
def _move(pos, force, dt, inv_zeta, rate):
    for v in prange(pos.shape[0]):
        pos[v, 0] += dt * (force[v, 0] * inv_zeta + rate * pos[v, 1])
        pos[v, 1] += dt * force[v, 1] * inv_zeta


_OK, _INVERTED, _NONFINITE = 0, 1, 2


@kernel
def _advance(
    mesh, lx, ly, targets, rule, work, strain, time, t_end, rate, frequency, zeta, dt_tilde,
    dt_fixed, dt_max, max_steps, pass_id,
):  # fmt: skip
    steps = 0
    n_t1 = 0
    inv_zeta = 1.0 / zeta
    pos = mesh.pos
    while time < t_end and steps < max_steps:
        offset = (strain * ly) % lx
        lmin, fmax, amin, done, pass_id = relax_topology(
            mesh, lx, ly, offset, targets, rule, work, pass_id
        )
        n_t1 += done
        if not np.isfinite(fmax):
            return strain, time, steps, n_t1, pass_id, _NONFINITE
        if amin <= 0.0:
            return strain, time, steps, n_t1, pass_id, _INVERTED
        if dt_fixed > 0.0:
            dt = dt_fixed
        elif fmax > 0.0:
            dt = min(dt_tilde * lmin / fmax, dt_max)
        else:
            dt = dt_max
        last = time + dt >= t_end
        if last:
            dt = t_end - time
        gd = rate * np.cos(frequency * (time + 0.5 * dt)) if frequency > 0.0 else rate
        _move(pos, work.force, dt, inv_zeta, gd)
        strain += gd * dt
        time = t_end if last else time + dt
        wrap_positions(pos, lx, ly, (strain * ly) % lx)
        steps += 1
    return strain, time, steps, n_t1, pass_id, _OK


def advance(
    system: System,
    time: float,
    t_end: float,
    rate: float,
    max_steps: int = 2**62,
    frequency: float = 0.0,
) -> tuple[float, int, int]:
    """Integrate from ``time`` to ``t_end`` (or for ``max_steps`` steps) at shear rate ``rate``.

    Parameters
    ----------
    system : System
        Updated in place (positions, topology, ``tissue.strain``).
    time, t_end : float
        Current and target time.
    rate : float
        Shear rate ``gd`` (1/time), or its amplitude when ``frequency > 0``.
    max_steps : int
        Stop after this many steps even if ``t_end`` is not reached.
    frequency : float
        Angular frequency of a harmonic rate ``rate cos(frequency t)``; 0 for a constant rate.

    Returns
    -------
    time : float
        Time reached (``t_end`` unless ``max_steps`` ran out first).
    steps, n_t1 : int
        Steps taken and T1 transitions performed.

    Raises
    ------
    CellInversionError
        If a cell area became non-positive.
    NonFiniteStateError
        If a force became NaN or infinite (the time and strain are in the message).
    """
    t, p = system.tissue, system.parameters
    strain, time, steps, n_t1, system.pass_id, status = _advance(
        system.mesh, t.box[0], t.box[1], system.targets, system.rule, system.work, t.strain,
        time, t_end, rate, frequency, p.zeta, p.dt_tilde, 0.0 if p.dt is None else p.dt,
        p.dt_max, max_steps, system.pass_id,
    )  # fmt: skip
    t.strain = strain
    if status == _INVERTED:
        raise CellInversionError(
            f"a cell inverted at t = {time:.6g} (strain {strain:.6g}); use a smaller dt_tilde or dt"
        )
    if status == _NONFINITE:
        raise NonFiniteStateError(
            f"non-finite vertex forces (NaN or inf) at t = {time:.6g} (strain {strain:.6g})"
        )
    return time, int(steps), int(n_t1)
