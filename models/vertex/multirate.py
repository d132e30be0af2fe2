"""Multirate Runge-Kutta-Chebyshev stepping (``scheme="multirate"``).

In the flowing state the ``rkc`` step collapses around every T1: it is capped to land the
shrinking edge just below ``l_c``, and after the flip the fresh short edge and its
neighbours relax within about one time unit while the rest of the tissue barely moves, so
the error control (a maximum over the vertices) regrows the step of the whole tissue at
that spot's pace (at 1024 cells and gd = 1e-3 about 10 steps per T1; ``docs/vertex.md``).
Here the fast spot is integrated on its own:

1. one RKC2 step of size ``h`` for the whole tissue (the stages, error estimate, caps and
   spectral radius of :mod:`~rheoframe.models.vertex.rkc`), with the local error of every
   vertex;
2. if the largest error exceeds ``position_tol`` (the step ``rkc`` would reject), the
   *patch* (every vertex of every cell around a vertex whose error exceeds
   :data:`PATCH_ERROR` ``position_tol``; at most :data:`MAX_PATCH` of the vertices, else
   the step is halved) is integrated again over the same interval by error-controlled
   Heun-Euler substeps on its own forces (the controller of ``"adaptive"``, the same
   tolerance), its outer neighbours moving on the straight line between their start and
   RKC end positions; substeps that would cost more than the RKC step
   (``s N_v / N_patch`` tries) are given up, and the step is judged as an ``rkc`` one;
3. if a patch edge crosses below ``l_c`` during the substeps, the step ends there (the
   other vertices interpolated to that time), so that its T1 check comes just after it;
4. the step is accepted if the error of the vertices outside the patch is below
   ``position_tol``, and the next step is chosen from it; a step shortened by a cap (the
   landing on a T1) does not shorten the next one, which resumes at the former size.

A step whose error is within the tolerance is an ``rkc`` step.  The state is that of
``rkc`` (step, spectral radius and its age), so checkpoints resume bit for bit.
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .box import affine, cell_at
from .energy import compute_forces, vertex_force
from .geometry import cell_edge, min_image, wrap_positions
from .rkc import rkc_accept, rkc_h_max, rkc_reject, rkc_shorter, rkc_stages, rkc_start, rkc_try
from .stepping import MIN_STEP, OK, STALLED, land, strain_at

__all__ = ["step_multirate", "MAX_PATCH", "PATCH_ERROR"]

#: Largest fraction of the vertices a patch may hold; a step with a larger one is rejected.
MAX_PATCH = 0.25
#: The patch holds every vertex whose error exceeds this fraction of the tolerance: the rest
#: then allows the next step to grow (up to 1.2x).
PATCH_ERROR = 0.3


@kernel
def _patch(mesh, e2, tol2, mark, cmark):
    """Vertices of the cells around every vertex with ``e2 > tol2`` (``mark = 1``), their
    outer neighbours in those cells' neighbours (``mark = 2``) and the cells whose forces
    they need (``cmark = 1``); returns ``(patch, outer, cells)`` index arrays.
    """
    nv = mesh.pos.shape[0]
    cell_vertices, cell_sides, vertex_cells = mesh.cell_vertices, mesh.cell_sides, mesh.vertex_cells
    mark[:] = 0
    cmark[:] = 0
    for v in range(nv):
        if e2[v] > tol2:
            for k in range(3):
                c = vertex_cells[v, k]
                for j in range(cell_sides[c]):
                    mark[cell_vertices[c, j]] = 1
    n_patch = 0
    for v in range(nv):
        if mark[v] == 1:
            n_patch += 1
            for k in range(3):
                cmark[vertex_cells[v, k]] = 1
    n_cells = 0
    for c in range(cmark.shape[0]):
        if cmark[c] == 1:
            n_cells += 1
            for j in range(cell_sides[c]):
                w = cell_vertices[c, j]
                if mark[w] == 0:
                    mark[w] = 2
    patch = np.empty(n_patch, dtype=np.int64)
    cells = np.empty(n_cells, dtype=np.int64)
    n_outer = 0
    for v in range(nv):
        n_outer += mark[v] == 2
    outer = np.empty(n_outer, dtype=np.int64)
    i = j = 0
    for v in range(nv):
        if mark[v] == 1:
            patch[i] = v
            i += 1
        elif mark[v] == 2:
            outer[j] = v
            j += 1
    i = 0
    for c in range(cmark.shape[0]):
        if cmark[c] == 1:
            cells[i] = c
            i += 1
    return patch, outer, cells


@kernel
def _patch_velocity(mesh, lat, box, targets, patch, cells, pressure, tension, inv_zeta,
                    gd, out):  # fmt: skip
    """Velocities of the patch vertices into ``out`` (n_patch, 2) from the areas and
    perimeters of ``cells``; False if a cell has inverted or a force is not finite.
    """
    pos = mesh.pos
    for c in cells:
        n = mesh.cell_sides[c]
        rx = ry = a = p = 0.0
        for k in range(n):
            dx, dy = cell_edge(pos, mesh.cell_vertices, c, k, n, box)
            a += rx * dy - dx * ry
            p += np.sqrt(dx * dx + dy * dy)
            rx += dx
            ry += dy
        if not 0.5 * a > 0.0:
            return False
        pressure[c] = targets.k_area * (0.5 * a - targets.area0[c])
        tension[c] = targets.k_perimeter * (p - targets.perimeter0[c])
    for i in range(patch.shape[0]):
        v = patch[i]
        fx, fy, _ = vertex_force(pos, mesh.vertex_neighbors, mesh.vertex_cells, v, box,
                                 pressure, tension)  # fmt: skip
        if not (np.isfinite(fx) and np.isfinite(fy)):
            return False
        ux, uy = affine(lat, pos[v, 0], pos[v, 1])
        out[i, 0] = fx * inv_zeta + gd * ux
        out[i, 1] = fy * inv_zeta + gd * uy
    return True


@kernel
def _short_edges(mesh, box, patch, mark, l_c):
    """Number of edges at a patch vertex shorter than ``l_c``."""
    pos = mesh.pos
    count = 0
    for a in patch:
        for k in range(3):
            b = mesh.vertex_neighbors[a, k]
            if mark[b] == 1 and b < a:
                continue
            dx, dy = min_image(pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], box)
            count += dx * dx + dy * dy < l_c * l_c
    return count


@kernel
def _substep_patch(mesh, lat, targets, inv_zeta, tol, l_c, strain, time, h, rate, frequency,
                   x0, v0, x1, patch, outer, cells, mark, budget):  # fmt: skip
    """Heun-Euler substeps of the patch over ``[time, time + h]``, the outer vertices on the
    line from ``x0`` to ``x1``; leaves the patch's unwrapped end positions in ``mesh.pos``.
    Returns the interval covered: ``h``, less if a patch edge crossed below ``l_c`` (the
    substeps stop there), 0 if the substeps stalled or a patch cell inverted, -1 if they
    needed more than ``budget`` tries.
    """
    pos = mesh.pos
    n = patch.shape[0]
    nc = mesh.cell_sides.shape[0]
    pressure, tension = np.empty(nc), np.empty(nc)
    xp, vp, vq = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    for i in range(n):
        v = patch[i]
        xp[i, 0], xp[i, 1] = x0[v, 0], x0[v, 1]
        vp[i, 0], vp[i, 1] = v0[v, 0], v0[v, 1]
        pos[v, 0], pos[v, 1] = x0[v, 0], x0[v, 1]
    for v in outer:
        pos[v, 0], pos[v, 1] = x0[v, 0], x0[v, 1]
    short = _short_edges(mesh, cell_at(lat, strain), patch, mark, l_c)
    tau, hs, rejected, tries = 0.0, h, False, 0
    while tau < h:
        tries += 1
        if tries > budget:
            return -1.0
        hh, last = land(tau, hs, h)
        if not last and hh < MIN_STEP:
            return 0.0
        theta = h if last else tau + hh
        for v in outer:
            pos[v, 0] = x0[v, 0] + theta / h * (x1[v, 0] - x0[v, 0])
            pos[v, 1] = x0[v, 1] + theta / h * (x1[v, 1] - x0[v, 1])
        for i in range(n):
            pos[patch[i], 0] = xp[i, 0] + hh * vp[i, 0]
            pos[patch[i], 1] = xp[i, 1] + hh * vp[i, 1]
        s1, gd1 = strain_at(strain, time, time + theta, rate, frequency)
        box1 = cell_at(lat, s1)
        err = np.inf
        if _patch_velocity(mesh, lat, box1, targets, patch, cells, pressure, tension,
                           inv_zeta, gd1, vq):  # fmt: skip
            err2 = 0.0
            for i in range(n):
                ex = 0.5 * hh * (vq[i, 0] - vp[i, 0])
                ey = 0.5 * hh * (vq[i, 1] - vp[i, 1])
                err2 = max(err2, ex * ex + ey * ey)
            err = np.sqrt(err2)
        if err <= tol:
            if not last or hh >= hs:
                grow = 2.0 if err == 0.0 else min(2.0, 0.9 * np.sqrt(tol / err))
                hs *= min(grow, 1.0) if rejected else grow
            rejected = False
            tau = theta
            for i in range(n):
                xp[i, 0], xp[i, 1] = pos[patch[i], 0], pos[patch[i], 1]
                vp[i, 0], vp[i, 1] = vq[i, 0], vq[i, 1]
            now = _short_edges(mesh, box1, patch, mark, l_c)
            if now > short and tau < h:
                return tau
            short = now
            continue
        rejected = True
        hs = hh * (0.2 if not np.isfinite(err) else max(0.2, 0.9 * np.sqrt(tol / err)))
    return h


@kernel
def step_multirate(
    mesh, lat, targets, rule, work, options, strain, time, t_end, rate, frequency, lmin,
    fmax, amin, control, scratch,
):  # fmt: skip
    """One accepted multirate step (see the module docstring); ``control`` and ``scratch``
    as for :func:`~rheoframe.models.vertex.rkc.step_rkc`.
    """
    inv_zeta = 1.0 / options.zeta
    tol = options.tol
    pos = mesh.pos
    nv = pos.shape[0]
    x0, v0, yj, e2 = scratch[0], scratch[1], scratch[3], scratch[5][:, 0]
    gd0, cap, rho = rkc_start(mesh, lat, targets, rule, work, options, strain, time, rate,
                              frequency, control, scratch)  # fmt: skip
    natural = control[0]
    dt = min(natural, cap)
    mark = np.zeros(nv, dtype=np.int8)
    cmark = np.zeros(mesh.cell_sides.shape[0], dtype=np.int8)
    rejected = False
    while True:
        dt = min(dt, rkc_h_max(rho))
        h, last = land(time, dt, t_end)
        if not last and h < MIN_STEP:
            control[0], control[1] = dt, rho
            return strain, time, lmin, fmax, amin, STALLED
        s = rkc_stages(h, rho)
        err, strain1, lmin, fmax, amin = rkc_try(
            mesh, lat, targets, work, inv_zeta, strain, time, h, rate, frequency, s,
            scratch, lmin, fmax, amin,
        )  # fmt: skip
        covered = h
        too_large = substepped = False
        if err > tol and np.isfinite(err):
            patch, outer, cells = _patch(mesh, e2, (PATCH_ERROR * tol) ** 2, mark, cmark)
            too_large = patch.shape[0] > MAX_PATCH * nv
            if not too_large:
                covered = _substep_patch(
                    mesh, lat, targets, inv_zeta, tol, rule.l_c, strain, time, h, rate,
                    frequency, x0, v0, yj, patch, outer, cells, mark, s * nv // patch.shape[0],
                )  # fmt: skip
                if covered < 0.0:  # dearer than the step: the plain rkc step is judged
                    for v in range(nv):
                        if mark[v] != 0:
                            pos[v, 0], pos[v, 1] = yj[v, 0], yj[v, 1]
                    wrap_positions(pos, cell_at(lat, strain1))
                    covered = h
                elif covered > 0.0:
                    substepped = True
                    err2 = 0.0
                    for v in range(nv):
                        if mark[v] != 1:
                            err2 = max(err2, e2[v])
                            pos[v, 0] = x0[v, 0] + covered / h * (yj[v, 0] - x0[v, 0])
                            pos[v, 1] = x0[v, 1] + covered / h * (yj[v, 1] - x0[v, 1])
                    err = np.sqrt(err2)
                    if covered < h:
                        last = False
                        strain1, _ = strain_at(strain, time, time + covered, rate, frequency)
                    wrap_positions(pos, cell_at(lat, strain1))
                    lmin, fmax, amin = compute_forces(
                        mesh, cell_at(lat, strain1), targets, work
                    )
                    if not (np.isfinite(fmax) and amin > 0.0):
                        err = np.inf
                else:
                    err = np.inf
        if err <= tol:  # a step shortened by a cap does not shorten the next one
            work.counters[4] += substepped
            rkc_accept(control, dt, h, last, err, tol, rejected, rho,
                       natural if cap < natural else 0.0)  # fmt: skip
            return strain1, t_end if last else time + covered, lmin, fmax, amin, OK
        dt = 0.5 * h if too_large else rkc_shorter(h, err, tol)
        rho = rkc_reject(mesh, lat, targets, work, inv_zeta, strain, gd0, rho, rejected,
                         control, scratch)  # fmt: skip
        rejected = True
