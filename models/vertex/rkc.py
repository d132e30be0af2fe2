"""Second-order Runge-Kutta-Chebyshev stepping (``scheme="rkc"``) of the overdamped dynamics.

``dx_n/dt = v_n(x, t) = F_n(x) / zeta + L(t) x_n`` is stiff: explicit Euler is stable
only for ``dt < 2 / rho`` with ``rho`` the spectral radius of the velocity Jacobian (about
12-20 here), however slowly the tissue deforms.  The damped RKC2 scheme of Sommeijer, Shampine
and Verwer (J. Comput. Appl. Math. 88, 315 (1997); damping ``eps = 2/13``) with ``s`` stages
is stable for ``dt rho <= beta(s) ~ 0.65 s^2``, so its cost per unit time falls like
``sqrt(rho / dt)`` when the accuracy allows long steps.

- ``s = 1 + floor(sqrt(1 + 1.54 dt rho))`` (at least 2, at most ``_MAX_STAGES``; a step
  that would need more is shortened to fit);
- ``rho`` is estimated by a nonlinear power iteration on finite differences of the
  velocity, ``(v(x + d) - v(x)) / |d|`` with ``|d|_max = 1e-6`` (length units), from a fixed
  pseudo-random start vector, to 0.1 % (at most 50 iterations), times 1.2; it is re-estimated
  every ``_RHO_EVERY`` accepted steps and after every rejected one (``rho`` and its age are
  part of the state, so resumed and chunked runs stay bit for bit);
- the local error is the RKC estimate ``max_n |0.8 (x_n - x_n+1) + 0.4 dt (v_n + v_n+1)|``
  (third order in ``dt``), kept below ``position_tol``; the next step is
  ``dt 0.8 (tol / err)^(1/3)`` times the last (at most 3x, and not larger right after a
  rejected step); the velocity at the new positions is the next step's first stage;
- as in ``"adaptive"``, T1s are resolved at step boundaries and a step is capped so that no
  edge shrinks by more than ``move_fraction`` of its length (to first order), the box strain
  advances exactly and the stages sit at the strains of their times;
- a step is also capped so that no shrinking edge longer than ``l_c`` passes below
  ``(1 - 1e-3) l_c`` (to first order): its T1 check comes just after it crosses ``l_c``, not
  up to one long step later.

Intermediate stages are not wrapped into the box (the affine velocity ``L x`` must see a
continuous ``x``; the minimum image handles positions slightly outside); the accepted
positions are.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._jit import kernel
from .box import affine, cell_at
from .energy import compute_forces
from .geometry import step_cap, wrap_positions
from .stepping import MIN_STEP, OK, STALLED, land, start_step, strain_at

__all__ = ["step_rkc"]

_MAX_STAGES = 200
_RHO_EVERY = 25


@kernel
def _velocity(mesh, lat, strain, gd, targets, work, inv_zeta, ypos, out):
    """Velocity ``F / zeta + L x`` at ``mesh.pos`` into ``out``; the affine term uses
    ``ypos`` (the unwrapped positions).  Returns ``ok`` (finite, no inverted cell).
    """
    lmin, fmax, amin = compute_forces(mesh, cell_at(lat, strain), targets, work)
    if not (np.isfinite(fmax) and amin > 0.0):
        return False
    force = work.force
    for v in range(out.shape[0]):
        ux, uy = affine(lat, ypos[v, 0], ypos[v, 1])
        out[v, 0] = force[v, 0] * inv_zeta + gd * ux
        out[v, 1] = force[v, 1] * inv_zeta + gd * uy
    return True


@kernel
def _spectral_radius(mesh, lat, strain, gd, targets, work, inv_zeta, x0, v0, z, dz, w):
    """Largest |eigenvalue| of the velocity Jacobian at ``x0`` (``v0 = v(x0)``), by a
    nonlinear power iteration from ``z``; leaves ``mesh.pos = x0``.  Counts itself in
    ``work.counters[3]`` and its force evaluations in ``work.counters[5]``.
    """
    work.counters[3] += 1
    evaluations = work.counters[2]
    pos = mesh.pos
    nv = pos.shape[0]
    amp = 0.0
    for v in range(nv):
        amp = max(amp, abs(z[v, 0]), abs(z[v, 1]))
    for v in range(nv):
        dz[v, 0] = 1e-6 * z[v, 0] / amp
        dz[v, 1] = 1e-6 * z[v, 1] / amp
    rho = 0.0
    for it in range(50):
        for v in range(nv):
            pos[v, 0] = x0[v, 0] + dz[v, 0]
            pos[v, 1] = x0[v, 1] + dz[v, 1]
        if not _velocity(mesh, lat, strain, gd, targets, work, inv_zeta, pos, w):
            break
        num = den = amp = 0.0
        for v in range(nv):
            w[v, 0] -= v0[v, 0]
            w[v, 1] -= v0[v, 1]
            num += w[v, 0] * w[v, 0] + w[v, 1] * w[v, 1]
            den += dz[v, 0] * dz[v, 0] + dz[v, 1] * dz[v, 1]
            amp = max(amp, abs(w[v, 0]), abs(w[v, 1]))
        new = np.sqrt(num / den)
        if amp == 0.0:
            break
        for v in range(nv):
            dz[v, 0] = 1e-6 * w[v, 0] / amp
            dz[v, 1] = 1e-6 * w[v, 1] / amp
        done = it > 0 and abs(new - rho) <= 1e-3 * new
        rho = new
        if done:
            break
    for v in range(nv):
        pos[v, 0] = x0[v, 0]
        pos[v, 1] = x0[v, 1]
    work.counters[5] += work.counters[2] - evaluations
    return 1.2 * rho


@kernel
def rkc_start(mesh, lat, targets, rule, work, options, strain, time, rate, frequency,
              control, scratch):  # fmt: skip
    """Start of an RKC step: the start positions and velocities into ``scratch[0:2]``, the
    rho estimate (renewed when its age is up); returns ``(gd0, cap, rho)`` with ``cap`` the
    largest step the edge caps allow.
    """
    inv_zeta = 1.0 / options.zeta
    force = work.force
    gd0 = rate * np.cos(frequency * time) if frequency > 0.0 else rate
    start_step(mesh.pos, force, inv_zeta, gd0, lat, scratch[0], scratch[1])
    cap = step_cap(mesh, lat, strain, force, inv_zeta, gd0,
                   options.move_fraction, rule.l_c)  # fmt: skip
    rho = control[1]
    if control[2] <= 0:
        rho = _spectral_radius(mesh, lat, strain, gd0, targets, work, inv_zeta, scratch[0],
                               scratch[1], scratch[6], scratch[5], scratch[4])  # fmt: skip
        control[2] = _RHO_EVERY
    return gd0, cap, rho


@njit(cache=True, inline="always")
def rkc_stages(h, rho):
    """Stages of a step ``h`` (stable for ``h rho``)."""
    return max(2, 1 + int(np.sqrt(1.0 + 1.54 * h * rho)))


@njit(cache=True, inline="always")
def rkc_h_max(rho):
    """Longest step :data:`_MAX_STAGES` stages keep stable."""
    return (_MAX_STAGES**2 - 2.0) / (1.54 * rho) if rho > 0.0 else np.inf


@kernel
def rkc_try(mesh, lat, targets, work, inv_zeta, strain, time, h, rate, frequency, s,
            scratch, lmin, fmax, amin):  # fmt: skip
    """An RKC step of ``h`` (``s`` stages) from ``scratch[0:2]``: ``mesh.pos`` the wrapped end
    positions with their forces in ``work``, ``scratch[3]`` the unwrapped ones and
    ``scratch[5][:, 0]`` each vertex's squared local error.  Returns ``(err, strain1, l_min,
    F_max, A_min)``; ``err`` is inf (and the last three unchanged) if a stage or the end has
    an inverted cell or a non-finite force.
    """
    pos = mesh.pos
    x0, v0, yj, e2 = scratch[0], scratch[1], scratch[3], scratch[5][:, 0]
    force = work.force
    ok = _rkc_step(
        mesh, lat, targets, work, inv_zeta, strain, time, h, rate, frequency, s,
        x0, v0, scratch[2], scratch[4],
    )  # fmt: skip
    strain1, gd1 = strain_at(strain, time, time + h, rate, frequency)
    # pos = unwrapped x_n+1; forces on the wrapped positions, as a resumed run sees them
    for v in range(pos.shape[0]):
        yj[v, 0] = pos[v, 0]
        yj[v, 1] = pos[v, 1]
    box1 = cell_at(lat, strain1)
    wrap_positions(pos, box1)
    err = np.inf
    if ok:
        lmin, fmax, amin = compute_forces(mesh, box1, targets, work)
        if np.isfinite(fmax) and amin > 0.0:
            err2 = 0.0
            for v in range(pos.shape[0]):
                ux, uy = affine(lat, yj[v, 0], yj[v, 1])
                ex = 0.8 * (x0[v, 0] - yj[v, 0]) + 0.4 * h * (
                    v0[v, 0] + force[v, 0] * inv_zeta + gd1 * ux
                )
                ey = 0.8 * (x0[v, 1] - yj[v, 1]) + 0.4 * h * (
                    v0[v, 1] + force[v, 1] * inv_zeta + gd1 * uy
                )
                e2[v] = ex * ex + ey * ey
                err2 = max(err2, e2[v])
            err = np.sqrt(err2)
    return err, strain1, lmin, fmax, amin


@kernel
def rkc_accept(control, dt, h, last, err, tol, rejected, rho, floor):
    """Record an accepted step: the next step from ``err`` (at most 3x, not larger right
    after a rejection, at least ``floor`` then), ``rho`` and its age.
    """
    if not last or h >= dt:
        grow = 3.0 if err == 0.0 else min(3.0, 0.8 * (tol / err) ** (1.0 / 3.0))
        dt *= min(grow, 1.0) if rejected else grow
        if not rejected:
            dt = max(dt, floor)
    control[0], control[1] = dt, rho
    control[2] -= 1


@kernel
def rkc_reject(mesh, lat, targets, work, inv_zeta, strain, gd0, rho, rejected, control,
               scratch):  # fmt: skip
    """Undo a rejected step (back to ``scratch[0]``); after the first rejection of a step
    ``rho`` is estimated again (the instability may come from an underestimate).  Returns
    ``rho``.
    """
    pos, x0 = mesh.pos, scratch[0]
    work.counters[1] += 1
    for v in range(pos.shape[0]):
        pos[v, 0] = x0[v, 0]
        pos[v, 1] = x0[v, 1]
    if not rejected:
        rho = _spectral_radius(mesh, lat, strain, gd0, targets, work, inv_zeta, x0,
                               scratch[1], scratch[6], scratch[5], scratch[4])  # fmt: skip
        control[2] = _RHO_EVERY
    return rho


@njit(cache=True, inline="always")
def rkc_shorter(h, err, tol):
    """The step to retry after a rejected ``h``."""
    return h * (0.2 if not np.isfinite(err) else max(0.2, 0.8 * (tol / err) ** (1.0 / 3.0)))


@kernel
def step_rkc(
    mesh, lat, targets, rule, work, options, strain, time, t_end, rate, frequency, lmin,
    fmax, amin, control, scratch,
):  # fmt: skip
    """One accepted error-controlled RKC2 step (retried until its error is below ``tol``).

    ``control`` is ``[dt, rho, rho_age]``: the step tried first (on return, the next one),
    the spectral-radius estimate and the accepted steps left before it is re-estimated.
    ``scratch`` is (7, N_v, 2): start positions, start velocities, two stage arrays, a
    velocity and two power-iteration arrays (the last holding the fixed start vector).
    """
    inv_zeta = 1.0 / options.zeta
    tol = options.tol
    gd0, cap, rho = rkc_start(mesh, lat, targets, rule, work, options, strain, time, rate,
                              frequency, control, scratch)  # fmt: skip
    dt = min(control[0], cap)
    rejected = False
    while True:
        dt = min(dt, rkc_h_max(rho))
        h, last = land(time, dt, t_end)
        if not last and h < MIN_STEP:
            control[0], control[1] = dt, rho
            return strain, time, lmin, fmax, amin, STALLED
        err, strain1, lmin, fmax, amin = rkc_try(
            mesh, lat, targets, work, inv_zeta, strain, time, h, rate, frequency,
            rkc_stages(h, rho), scratch, lmin, fmax, amin,
        )  # fmt: skip
        if err <= tol:
            rkc_accept(control, dt, h, last, err, tol, rejected, rho, 0.0)
            return strain1, t_end if last else time + h, lmin, fmax, amin, OK
        dt = rkc_shorter(h, err, tol)
        rho = rkc_reject(mesh, lat, targets, work, inv_zeta, strain, gd0, rho, rejected,
                         control, scratch)  # fmt: skip
        rejected = True


@kernel
def _rkc_step(
    mesh, lat, targets, work, inv_zeta, strain, time, h, rate, frequency, s, x0, v0,
    yjm2, fj,
):  # fmt: skip
    """One damped RKC2 step of ``s`` stages from ``(x0, v0)``; leaves ``x_n+1`` (unwrapped)
    in ``mesh.pos``.  Returns False if a stage has a non-finite force or an inverted cell.
    """
    pos = mesh.pos  # holds Y_{j-1}
    nv = pos.shape[0]
    w0 = 1.0 + 2.0 / (13.0 * s * s)
    temp1 = w0 * w0 - 1.0
    temp2 = np.sqrt(temp1)
    arg = s * np.log(w0 + temp2)
    w1 = np.sinh(arg) * temp1 / (np.cosh(arg) * s * temp2 - w0 * np.sinh(arg))
    bjm1 = 1.0 / (4.0 * w0 * w0)
    bjm2 = bjm1
    mus = w1 * bjm1
    for v in range(nv):
        yjm2[v, 0] = x0[v, 0]
        yjm2[v, 1] = x0[v, 1]
        pos[v, 0] = x0[v, 0] + h * mus * v0[v, 0]
        pos[v, 1] = x0[v, 1] + h * mus * v0[v, 1]
    thjm2, thjm1 = 0.0, mus
    zjm1, zjm2, dzjm1, dzjm2, d2zjm1, d2zjm2 = w0, 1.0, 1.0, 0.0, 0.0, 0.0
    for _ in range(2, s + 1):
        zj = 2.0 * w0 * zjm1 - zjm2
        dzj = 2.0 * w0 * dzjm1 - dzjm2 + 2.0 * zjm1
        d2zj = 2.0 * w0 * d2zjm1 - d2zjm2 + 4.0 * dzjm1
        bj = d2zj / (dzj * dzj)
        ajm1 = 1.0 - zjm1 * bjm1
        mu = 2.0 * w0 * bj / bjm1
        nu = -bj / bjm2
        mus = mu * w1 / w0
        stage_strain, gd = strain_at(strain, time, time + h * thjm1, rate, frequency)
        if not _velocity(mesh, lat, stage_strain, gd, targets, work, inv_zeta, pos, fj):
            return False
        c0 = 1.0 - mu - nu
        for v in range(nv):
            for k in range(2):
                y = (
                    mu * pos[v, k] + nu * yjm2[v, k] + c0 * x0[v, k]
                    + h * mus * (fj[v, k] - ajm1 * v0[v, k])
                )  # fmt: skip
                yjm2[v, k] = pos[v, k]
                pos[v, k] = y
        thj = mu * thjm1 + nu * thjm2 + mus * (1.0 - ajm1)
        thjm2, thjm1 = thjm1, thj
        bjm2, bjm1 = bjm1, bj
        zjm2, zjm1 = zjm1, zj
        dzjm2, dzjm1 = dzjm1, dzj
        d2zjm2, d2zjm1 = d2zjm1, d2zj
    return True
