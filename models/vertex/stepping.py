"""What every time-stepping scheme shares: status codes, the smallest step, landing on
``t_end``, the exact box strain and the start of an error-controlled step.

A scheme is one step kernel; the loop around it (T1 pass at the step start, checks, step
count, landing) is :func:`~rheoframe.models.vertex.dynamics.advance`'s one compiled driver.
A step kernel takes ``(mesh, lat, targets, rule, work, options, strain, time, t_end, rate,
frequency, lmin, fmax, control, scratch)``: the configuration with its forces at ``time``
(``work``; ``lmin``, ``fmax`` from them, every T1 resolved), the
:class:`~rheoframe.models.vertex.state.Stepping` options, the controller state ``control``
(``[dt, rho, rho_age]``, updated in place) and the (7, N_v, 2) work arrays ``scratch``.  It
advances the positions (wrapped) and returns ``(strain, time, l_min, F_max, A_min,
status)`` with the forces of the new configuration in ``work``, or the old state with a
status other than :data:`OK`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._jit import kernel
from .box import affine

__all__ = ["OK", "INVERTED", "NONFINITE", "STALLED", "MIN_STEP", "land", "strain_at",
           "start_step"]

#: step statuses: accepted, a cell inverted, a non-finite force, the step fell below MIN_STEP
OK, INVERTED, NONFINITE, STALLED = 0, 1, 2, 3

#: Smallest time step (time units ``zeta / kA``) of every scheme before a run counts as
#: stalled: three orders below the paper's step at the forced-flip length ``l_force``
#: (``0.01 l_force / F_max``).
MIN_STEP = 1e-9


@njit(cache=True, inline="always")
def land(time: float, dt: float, t_end: float):
    """``(h, last)``: the step ``dt``, or the rest up to ``t_end`` if it reaches it."""
    last = time + dt >= t_end
    return (t_end - time if last else dt), last


@kernel
def strain_at(strain, time, t, rate, frequency):
    """Box strain and rate at time ``t`` from ``strain`` at ``time`` (exact)."""
    if frequency > 0.0:
        s = strain + rate / frequency * (np.sin(frequency * t) - np.sin(frequency * time))
        return s, rate * np.cos(frequency * t)
    return strain + rate * (t - time), rate


@kernel
def start_step(pos, force, inv_zeta, gd, lat, x0, v0):
    """Keep the start positions in ``x0`` and the velocities ``F / zeta + L x`` (``L`` the
    rate ``gd`` times the flow of lattice ``lat``) in ``v0`` (both (N_v, 2)).
    """
    for v in range(pos.shape[0]):
        x0[v, 0] = pos[v, 0]
        x0[v, 1] = pos[v, 1]
        ux, uy = affine(lat, pos[v, 0], pos[v, 1])
        v0[v, 0] = force[v, 0] * inv_zeta + gd * ux
        v0[v, 1] = force[v, 1] * inv_zeta + gd * uy
