"""Overdamped vertex dynamics in a periodic box deformed by the flow.

``dx_n/dt = F_n / zeta + L(t) x_n``: simple shear (``gd(t) y_n x_hat``, Lees-Edwards box)
or planar extension (``e(t) (x_n, -y_n)``, Kraynik-Reinelt box), as the tissue's
:class:`~rheoframe.models.vertex.box.Lattice` says.  Four schemes (``VertexParameters.scheme``):

``"paper"``
    Explicit Euler with the paper's step ``dt = dt_tilde l_min / F_max`` (capped at
    ``dt_max``) or a fixed step ``dt``.  The rate is evaluated at the middle of each step for
    both the vertices and the box strain (so they stay consistent).
``"adaptive"``
    Error-controlled explicit Euler with the embedded Heun-Euler error estimate: the local
    error of a step is ``max_n |dt/2 (v_n(x + dt v) - v_n(x))|`` (the Euler-Heun difference),
    kept below ``position_tol`` (length units), and the next step is ``dt 0.9 sqrt(tol / err)``
    (the local error is second order; at most 2x larger, and not larger right after a rejected
    step).  The velocity at the new positions is the next step's, so a step costs one force
    evaluation, as the paper's does.  A step is also capped so that no edge shrinks
    by more than ``move_fraction`` (default 1/2) of its length, to first order
    (``dt <= move_fraction l / (-dl/dt)`` over the shrinking edges): an edge cannot pass
    through zero length between two T1 checks, while vertices sliding along their edges or
    edges growing do not limit the step.  The box strain advances exactly
    (``rate / w [sin w t]`` for a harmonic rate); the vertices' affine motion is part of the
    error estimate.  The step does not shrink with the single shortest edge of the tissue; it
    is bounded by the stability of explicit Euler (``dt < 2 / lambda_max``, about 0.17 here).

``"rkc"`` (default)
    Error-controlled damped Runge-Kutta-Chebyshev (second order, ``s`` stages chosen from a
    spectral-radius estimate), stable far beyond explicit Euler's bound; see
    :mod:`~rheoframe.models.vertex.rkc`.
``"multirate"``
    ``rkc`` steps for the tissue, with the fast spots (the relaxation after a T1) integrated
    again by substeps of their own; see :mod:`~rheoframe.models.vertex.multirate`.

All share one compiled loop: every step starts from the forces of the current
configuration with a T1 pass when an edge is shorter than ``l_c``
(:func:`~rheoframe.models.vertex.t1.resolve_t1`: T1s at step boundaries), checks that no
cell has inverted and that every force is finite, and hands over to the scheme's step kernel
(:mod:`~rheoframe.models.vertex.euler`, :mod:`~rheoframe.models.vertex.rkc`,
:mod:`~rheoframe.models.vertex.multirate`; their interface
in :mod:`~rheoframe.models.vertex.stepping`), which lands exactly on ``t_end`` and leaves the
forces of the new configuration.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rheoframe.solvers import SolverError

from ._jit import kernel
from .box import cell_at
from .energy import compute_forces
from .euler import step_adaptive, step_paper
from .geometry import unclosed_cells
from .multirate import step_multirate
from .rkc import step_rkc
from .state import Stepping
from .stepping import INVERTED, MIN_STEP, NONFINITE, OK, STALLED
from .system import System
from .t1 import resolve_t1

if TYPE_CHECKING:
    from rheoframe.analysis.response import Response

__all__ = ["advance", "check_box", "VertexRunError", "BoxTooSmallError", "CellInversionError",
           "NonFiniteStateError", "StepStallError", "MIN_STEP"]


class VertexRunError(Exception):
    """Base of the errors that stop a vertex run part-way; each carries what was reached.

    ``except VertexRunError as err`` catches all of them: :class:`CellInversionError`,
    :class:`BoxTooSmallError` and :class:`StepStallError` (also subclasses of
    :class:`~rheoframe.solvers.SolverError`) and :class:`NonFiniteStateError` (also a
    ``FloatingPointError``).

    Attributes
    ----------
    partial : Response or None
        The run's :class:`~rheoframe.analysis.response.Response` over the outputs recorded before
        the failure, exactly as the full run would have returned them up to there, with
        ``info["partial"] = True`` and ``info["error"]`` (the error's type and message).
        Set when the error leaves :meth:`VertexModel.respond
        <rheoframe.models.vertex.VertexModel.respond>` (or ``QuasistaticShear.run``); None
        when no output was reached (a failure before the first output time, or while the
        rest state is built).
    """

    partial: Response | None = None


class CellInversionError(SolverError, VertexRunError):
    """A cell area became non-positive: the step was too large for the configuration."""


class NonFiniteStateError(FloatingPointError, VertexRunError):
    """Vertex positions or forces became NaN or infinite."""


class BoxTooSmallError(SolverError, VertexRunError):
    """A cell stretched across half the periodic box: its minimum-image geometry is wrong."""


def check_box(tissue, time: float) -> None:
    """``BoxTooSmallError`` naming the cells, ``time`` and strain if some cell's polygon no
    longer closes under the minimum image (:func:`~.geometry.unclosed_cells`).
    """
    cells = unclosed_cells(tissue)
    if cells.size:
        raise BoxTooSmallError(
            f"cell(s) {', '.join(map(str, cells[:5]))} stretched across half the periodic box "
            f"(side {min(tissue.box):.4g}) by t = {time:.6g} (strain {tissue.strain:.6g}): their "
            f"minimum-image polygons no longer close, so areas and forces would be wrong; the "
            f"tissue is too small for this strain, use more cells"
        )


class StepStallError(SolverError, VertexRunError):
    """The time step fell below :data:`MIN_STEP`: the run cannot advance (an edge shrinking
    to zero that no T1 can remove).
    """


#: the step kernels, by their index in the compiled driver
SCHEMES = {"paper": 0, "adaptive": 1, "rkc": 2, "multirate": 3}


@kernel
def _drive(
    scheme, mesh, lat, targets, rule, work, options, strain, time, t_end, rate, frequency,
    max_steps, pass_id, control, scratch,
):  # fmt: skip
    """The stepping loop of every scheme: forces, then per step a T1 pass, the checks and
    one step of ``scheme`` (an index into :data:`SCHEMES`); returns ``(strain, time, steps,
    n_t1, pass_id, status)``.
    """
    steps = 0
    n_t1 = 0
    status = OK
    lmin, fmax, amin = compute_forces(mesh, cell_at(lat, strain), targets, work)
    while time < t_end and steps < max_steps:
        lmin, fmax, amin, done, pass_id = resolve_t1(
            mesh, cell_at(lat, strain), targets, rule, work, pass_id, lmin, fmax, amin
        )
        n_t1 += done
        if not np.isfinite(fmax):
            status = NONFINITE
            break
        if amin <= 0.0:
            status = INVERTED
            break
        args = (mesh, lat, targets, rule, work, options, strain, time, t_end, rate,
                frequency, lmin, fmax, amin, control, scratch)  # fmt: skip
        if scheme == 0:
            strain, time, lmin, fmax, amin, status = step_paper(*args)
        elif scheme == 1:
            strain, time, lmin, fmax, amin, status = step_adaptive(*args)
        elif scheme == 2:
            strain, time, lmin, fmax, amin, status = step_rkc(*args)
        else:
            strain, time, lmin, fmax, amin, status = step_multirate(*args)
        if status != OK:
            break
        steps += 1
    return strain, time, steps, n_t1, pass_id, status


def advance(
    system: System,
    time: float,
    t_end: float,
    rate: float,
    max_steps: int = 2**62,
    frequency: float = 0.0,
) -> tuple[float, int, int]:
    """Integrate from ``time`` to ``t_end`` (or for ``max_steps`` steps) at rate ``rate``.

    Parameters
    ----------
    system : System
        Updated in place (positions, topology, ``tissue.strain``).
    time, t_end : float
        Current and target time.
    rate : float
        Shear rate ``gd`` or extension rate ``e`` (1/time, the flow of the tissue's lattice),
        or its amplitude when ``frequency > 0``.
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
    BoxTooSmallError
        If the run failed with a cell stretched across half the periodic box.
    CellInversionError
        If a cell area became non-positive.
    NonFiniteStateError
        If a force became NaN or infinite (the time and strain are in the message).
    StepStallError
        If the step fell below :data:`MIN_STEP` (the run cannot advance).
    """
    t, p = system.tissue, system.parameters
    scheme = SCHEMES["paper" if p.dt is not None else p.scheme]
    options = Stepping(p.zeta, p.position_tol, p.move_fraction, p.dt_tilde, p.dt_max,
                       0.0 if p.dt is None else p.dt)  # fmt: skip
    control = np.array([system.dt_next, system.rho, system.rho_age], dtype=float)
    strain, time, steps, n_t1, system.pass_id, status = _drive(
        scheme, system.mesh, t.lattice, system.targets, system.rule, system.work,
        options, t.strain, time, t_end, rate, frequency, max_steps, system.pass_id, control,
        system.scratch(),
    )  # fmt: skip
    system.dt_next, system.rho, system.rho_age = float(control[0]), float(control[1]), int(
        control[2]
    )
    t.strain = strain
    if status in (STALLED, NONFINITE):  # named so if a cell spanning half the box explains it
        check_box(t, time)
    if status == INVERTED:
        spanning = unclosed_cells(t)
        also = (f"; cell(s) {', '.join(map(str, spanning[:5]))} now span half the periodic box"
                f" (a step too large, or a tissue too small for this strain)"
                if spanning.size else "")
        raise CellInversionError(
            f"a cell inverted at t = {time:.6g} (strain {strain:.6g}); use a smaller dt_tilde or "
            f"dt{also}"
        )
    if status == NONFINITE:
        raise NonFiniteStateError(
            f"non-finite vertex forces (NaN or inf) at t = {time:.6g} (strain {strain:.6g})"
        )
    if status == STALLED:
        raise StepStallError(
            f"the time step fell below {MIN_STEP:g} at t = {time:.6g} (strain {strain:.6g}): "
            f"the configuration cannot be advanced (a cell or an edge collapsing that no T1 "
            f"resolves); use more cells or another seed"
        )
    return time, int(steps), int(n_t1)
