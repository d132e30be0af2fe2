"""The vertex model as a :class:`~rheoframe.material.Material`: simulation behind ``respond``."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow, FlowHistory
from rheoframe.material import Capabilities, Material, NotSupported, SteadyState
from rheoframe.validation import Choice, Integer, Real, real

from .box import KR_ANGLE, kraynik_reinelt
from .checkpoint import check_writable, load_checkpoint
from .dynamics import VertexRunError
from .fire import FireResult, minimize
from .observables import ORIENTATIONS
from .parameters import VertexParameters
from .resources import check_memory
from .run import check_resume, run_shear
from .steady import steady_window, window_mean
from .system import System
from .tiling import Tissue, random_tiling, rotated

__all__ = ["VertexModel"]

_log = logging.getLogger("rheoframe.vertex")


#: defaults of the settings ``repr`` leaves out
REPR_DEFAULTS = {"relax_ftol": 1e-8, "relax_etol": 1e-12, "relax_max_steps": 200_000,
                 "orientation": "paper"}

#: The checks of the model's own settings (:mod:`rheoframe.validation`); the physics are
#: checked by :class:`VertexParameters`.
RULES = {"n_cells": Integer(16), "seed": Integer(0), "relax_ftol": Real(0.0),
         "relax_etol": Real(0.0, closed="lower"), "relax_max_steps": Integer(1),
         "orientation": Choice(tuple(ORIENTATIONS))}

#: The names ``**physics`` accepts (every :class:`VertexParameters` field but ``p0``).
PHYSICS = tuple(f.name for f in dataclasses.fields(VertexParameters) if f.name != "p0")

#: The velocity-gradient patterns ``respond`` runs: simple shear and planar extension.
SHEAR_PATTERN = [[0.0, 1.0], [0.0, 0.0]]
EXTENSION_PATTERN = [[1.0, 0.0], [0.0, -1.0]]

#: The fields of a response, in order.
FIELDS = ("perimeter", "orientation", "t1_count", "energy", "steps", "paper_stress",
          *(f"orientation_{name}" for name in ORIENTATIONS))


def kraynik_reinelt_tissue(tissue: Tissue, phase: float = 0.0) -> Tissue:
    """``tissue`` (a square Lees-Edwards box at strain 0) turned by the Kraynik-Reinelt angle
    into the planar-extension box :func:`~rheoframe.models.vertex.box.kraynik_reinelt`
    (the same periodic tiling, rotated: energy and topology unchanged).

    Parameters
    ----------
    tissue : Tissue
        A configuration in a square box at strain 0 (not changed).
    phase : float
        Remap phase of the box, in ``[0, KR_PERIOD)``.

    Raises
    ------
    ValueError
        If the box is not square or the tissue is strained.
    """
    lx, ly = tissue.box
    if lx != ly or tissue.strain != 0.0 or tissue.lattice.kind != 0:
        raise ValueError(f"a Kraynik-Reinelt box needs an unstrained square box, got sides "
                         f"{lx:g} x {ly:g} at strain {tissue.strain:g}")
    return rotated(tissue, KR_ANGLE, kraynik_reinelt(float(lx), phase))


class VertexModel(Material):
    """2D vertex model of a confluent tissue, sheared with Lees-Edwards boundaries or
    extended in a Kraynik-Reinelt box.

    The rest state is a periodic random Voronoi tiling (seeded), 50:50 bidisperse, relaxed
    by FIRE with T1 transitions at zero strain.  ``respond`` integrates the overdamped
    dynamics from it; stresses are in units of ``kA A0^2`` (``A0 = 1``), times in ``zeta / kA``.

    Every setting is checked here, before anything is built (:mod:`rheoframe.validation`:
    ``TypeError`` for a value of the wrong type, bools included, ``ValueError`` out of range,
    each naming the parameter), and so is the memory the model will need.

    Parameters
    ----------
    p0 : float
        Target shape index ``P0_c / sqrt(A0_c)`` (> 0; transition near 3.85 for this tiling).
    n_cells : int
        Number of cells ``N_c`` (>= 16; the paper: 4096).  A tissue that cannot fit in this
        machine's memory (an estimated
        :data:`~rheoframe.models.vertex.resources.MEMORY_PER_CELL` bytes per cell) is
        refused with a ``ValueError`` naming the estimate.
    seed : int
        Seed of the initial tiling (>= 0).
    relax_ftol : float
        Force tolerance of the rest-state relaxation (> 0).
    relax_etol : float
        Energy per cell below which the rest state counts as a zero-energy ground state
        (>= 0; reached above the transition).
    relax_max_steps : int
        FIRE iteration limit for the rest state (>= 1).
    orientation : str
        Normalisation of the ``orientation`` output, a key of
        :data:`~rheoframe.models.vertex.observables.ORIENTATIONS`: ``"paper"`` (default,
        ``(1/nu_c) sum_e l t t`` as the paper writes it), ``"edge_sum"`` (no ``1/nu_c``) or
        ``"shape_index"`` (``1/sqrt(A_c)``: trace = the cell shape index).  Every response
        also carries all three as ``orientation_<name>``.
    **physics
        Further :class:`VertexParameters` (``k_area``, ``k_perimeter``, ``small_area``,
        ``large_area``, ``area_per_cell``, ``zeta``, ``l_c``, ``l_new``, ``t1_rule``,
        ``l_force``, ``dt_tilde``, ``dt_max``, ``dt``).

    Examples
    --------
    >>> model = VertexModel(p0=3.9, n_cells=16, seed=1)
    >>> model.parameters["n_cells"]
    16
    """

    #: ``respond`` takes ``checkpoint``, ``checkpoint_interval``, ``resume`` and ``callback``.
    capabilities = Capabilities(checkpoint=True)

    def __init__(
        self,
        p0: float,
        n_cells: int = 256,
        seed: int = 0,
        *,
        relax_ftol: float = 1e-8,
        relax_etol: float = 1e-12,
        relax_max_steps: int = 200_000,
        orientation: str = "paper",
        **physics: float | str,
    ) -> None:
        given = {"n_cells": n_cells, "seed": seed, "relax_ftol": relax_ftol,
                 "relax_etol": relax_etol, "relax_max_steps": relax_max_steps,
                 "orientation": orientation}
        checked = {name: RULES[name](name, value) for name, value in given.items()}
        unknown = sorted(set(physics) - set(PHYSICS))
        if unknown:
            raise TypeError(f"VertexModel has no setting(s) {unknown}; settings are "
                            f"{sorted([*RULES, 'p0', *PHYSICS])}")
        self.physics = VertexParameters(p0=p0, **physics)
        check_memory(checked["n_cells"])
        self.orientation = checked["orientation"]
        self._given = dict(physics)
        self.n_cells = checked["n_cells"]
        self.seed = checked["seed"]
        self._relax = (checked["relax_ftol"], checked["relax_etol"],
                       checked["relax_max_steps"])
        self._rest: tuple[Tissue, FireResult] | None = None

    def __repr__(self) -> str:
        """``VertexModel(p0=..., n_cells=..., seed=...)`` and every setting off its default."""
        ftol, etol, max_steps = self._relax
        given = dict(self._given, relax_ftol=ftol, relax_etol=etol,
                     relax_max_steps=max_steps, orientation=self.orientation)
        changed = [f"{k}={v!r}" for k, v in given.items() if v != REPR_DEFAULTS.get(k)]
        return (f"VertexModel(p0={self.physics.p0!r}, n_cells={self.n_cells}, seed={self.seed}"
                + "".join(f", {c}" for c in changed) + ")")

    @property
    def parameters(self) -> dict[str, float | str]:
        """All parameters by name (physics, ``n_cells``, ``seed``, relaxation, orientation)."""
        ftol, etol, max_steps = self._relax
        return dict(
            self.physics.to_dict(),
            n_cells=self.n_cells,
            seed=self.seed,
            relax_ftol=ftol,
            relax_etol=etol,
            relax_max_steps=max_steps,
            orientation=self.orientation,
        )

    def rest_state(self) -> tuple[Tissue, FireResult]:
        """The relaxed zero-shear configuration (a fresh copy) and how its relaxation went."""
        if self._rest is None:
            ftol, etol, max_steps = self._relax
            tissue = random_tiling(self.n_cells, self.seed, self.physics.area_per_cell)
            result = minimize(System(tissue, self.physics), ftol, etol, max_steps)
            self._rest = (tissue, result)
        tissue, result = self._rest
        return tissue.copy(), result

    def system(self) -> System:
        """A :class:`System` holding a fresh copy of the rest state."""
        return System(self.rest_state()[0], self.physics)

    def respond(
        self,
        flow: Flow,
        times: np.ndarray,
        *,
        progress: bool = False,
        checkpoint: str | Path | None = None,
        checkpoint_interval: float = 60.0,
        resume: bool = False,
        callback: Callable[[int, dict], None] | None = None,
        **options,
    ) -> Response:
        """Simulate simple shear or planar extension switched on at ``t = 0`` from the rest
        state.

        Planar extension runs in a Kraynik-Reinelt box (:func:`kraynik_reinelt_tissue`: the
        rest state turned by the magic angle, remapped every Hencky strain 0.9624), so any
        Hencky strain is reached; simple shear in a Lees-Edwards box
        (:mod:`~rheoframe.models.vertex.box`).

        Parameters
        ----------
        flow : Flow or FlowHistory
            Simple shear (``shape`` ``((0, 1), (0, 0))``) or planar extension (``((1, 0),
            (0, -1))``), at a constant rate, oscillatory (``rate cos(w t)``) or piecewise
            constant (a :class:`~rheoframe.flow.FlowHistory`, e.g. a strain ramp then rest);
            other velocity-gradient patterns (mixed or rotated flows) raise
            ``NotSupported``.
        times : ndarray, shape (n,)
            Increasing output times ``>= 0``.
        progress : bool
            Show a ``tqdm`` progress bar.
        checkpoint : str or Path, optional
            Checkpoint file (``.npz``), checked writable before the run starts and written as
            soon as the rest state exists, every ``checkpoint_interval`` wall seconds, at the
            end and on Ctrl-C (see :func:`~rheoframe.models.vertex.run.run_shear`).
        checkpoint_interval : float
            Wall seconds between checkpoints (>= 0, default 60).
        resume : bool
            Continue from ``checkpoint`` (required) if the file exists, without rebuilding
            the rest state: the result is bit for bit that of an uninterrupted run.  The file
            must belong to this run (same model, parameters and flow; its output times a
            prefix of ``times``), else ``ValueError``; a damaged file raises
            :class:`~rheoframe.models.vertex.checkpoint.CheckpointError`.  A missing file
            starts the run from the rest state (``info["resumed_from"]`` is then ``None``).
        callback : callable, optional
            Called as ``callback(index, record)`` after each output.
        **options
            Options of other materials (e.g. solver ``events``) are not supported and raise
            ``ValueError``.

        Returns
        -------
        Response
            ``stress`` (n, 2, 2); fields ``perimeter`` (mean shape index), ``orientation``
            (n, 2, 2, cell-averaged shape tensor), ``t1_count`` (cumulative), ``energy`` (per
            cell), ``steps`` (cumulative), ``paper_stress`` (n, 2, 2, the paper's
            ``(1/N) sum F x`` form, equal to ``-(A_box / N_v) stress``) and
            ``orientation_<name>`` (n, 2, 2) for every normalisation.

        Raises
        ------
        VertexRunError
            If the run stops part-way: :class:`NonFiniteStateError` (the state turns NaN or
            inf), ``CellInversionError``, ``BoxTooSmallError``, ``StepStallError`` (the
            last three subclass :class:`~rheoframe.solvers.SolverError`).  The message names
            the time and strain (and the last checkpoint, which is kept); the error's
            ``partial`` attribute is the :class:`Response` over the outputs reached
            (``info["partial"]`` True, ``info["error"]`` the error), or None if none was.
        """
        if options:
            raise ValueError(f"VertexModel.respond does not support options {sorted(options)}")
        if getattr(flow, "control", None) != "rate":
            raise NotSupported(f"{self!r} follows an imposed rate (a Flow or FlowHistory), not "
                               f"{flow!r} (capabilities.stress_control is False)")
        pattern = np.asarray(flow.shape, dtype=float).tolist()
        if pattern not in (SHEAR_PATTERN, EXTENSION_PATTERN):
            raise NotSupported(f"{self!r} supports only simple shear and planar extension "
                               f"along the axes, got {flow.kind!r} with shape {flow.shape!r}")
        times = np.asarray(times, dtype=float)
        if (
            times.ndim != 1
            or times.size == 0
            or not np.all(np.isfinite(times))
            or times[0] < 0
            or np.any(np.diff(times) <= 0)
        ):
            raise ValueError("times must be a non-empty increasing 1-D array of finite values >= 0")
        checkpoint_interval = real("checkpoint_interval", checkpoint_interval, 0.0,
                                   closed="lower")
        header = {"model": "VertexModel", "parameters": self.parameters, "flow": flow.to_dict()}
        resumed = None
        if resume:
            if checkpoint is None:
                raise ValueError("resume=True needs checkpoint=PATH")
            if Path(checkpoint).exists():
                resumed = load_checkpoint(checkpoint)
                check_resume(dict(header, times=times.tolist()), checkpoint, resumed[3])
            else:
                _log.info("no checkpoint at %s: starting from the rest state", checkpoint)
        if checkpoint is not None:
            check_writable(checkpoint)
        if resumed is not None:  # the rest state is not rebuilt
            system = System(resumed[0], self.physics)
            rest_info = resumed[3].get("rest_state")
        else:
            tissue, relax = self.rest_state()
            if pattern == EXTENSION_PATTERN:
                tissue = kraynik_reinelt_tissue(tissue)
            system = System(tissue, self.physics)
            rest_info = {"converged": relax.converged, "fire_steps": relax.steps}
        header["rest_state"] = rest_info
        schedule = ()
        if isinstance(flow, FlowHistory):
            schedule = tuple(
                (float(end), f.rate) for end, f in zip(flow.ends(), flow.segments, strict=True)
            )
        try:
            records, info = run_shear(
                system,
                flow.segments[0].rate if schedule else flow.rate,
                times,
                header,
                schedule=schedule,
                progress=progress,
                checkpoint=checkpoint,
                checkpoint_interval=checkpoint_interval,
                resumed=resumed,
                callback=callback,
                frequency=flow.frequency or 0.0,
                orientation=self.orientation,
            )
        except VertexRunError as exc:
            records, info = exc.__dict__.pop("partial_outputs", ({}, {}))
            if records:
                info.update(rest_state=rest_info, partial=True,
                            error=f"{type(exc).__name__}: {exc}")
                exc.partial = self._response(flow, records, info)
            raise
        info["rest_state"] = rest_info
        return self._response(flow, records, info)

    def _response(self, flow: Flow, records: dict, info: dict) -> Response:
        """The :class:`Response` of a run's recorded outputs."""
        return Response(
            stress=records["stress"],
            fields={k: records[k] for k in FIELDS},
            parameters=self.parameters,
            model="VertexModel",
            flow=flow.to_dict(),
            info=info,
            time=records["time"],
            strain=records["strain"],
        )

    def steady_state(
        self,
        flow: Flow,
        *,
        strain: float = 10.0,
        n: int = 201,
        progress: bool = False,
        checkpoint: str | Path | None = None,
        **run_options,
    ) -> SteadyState:
        """Steady state measured from a startup run to ``strain``.

        The run is output at ``n`` equally spaced strains.  The steady window starts where
        automated equilibration detection (:func:`~rheoframe.models.vertex.steady.steady_window`,
        pymbar's ``detect_equilibration``) puts the end of the transient of the shear stress
        (of ``stress_xx - stress_yy`` in planar extension):
        the loading ramp and the overshoot are discarded.  The steady values are window
        averages; ``stress_error`` is their standard error from the statistical inefficiency
        (integrated autocorrelation time) of each stress component over the window.

        Parameters
        ----------
        flow : Flow
            Simple shear or planar extension with a nonzero rate.
        strain : float
            Total strain of the run (finite, > 0): shear or Hencky strain.
        n : int
            Number of outputs (>= 20).
        progress : bool
            Show a progress bar.
        checkpoint : str or Path, optional
            Checkpoint file of the run; the rate is added to its name
            (``run.npz`` -> ``run.rate0.01.npz``), so that one path serves a whole flow curve.
        **run_options
            ``checkpoint_interval``, ``resume``, ``callback``: passed to :meth:`respond`.

        Returns
        -------
        SteadyState
            ``stress`` and ``stress_error`` (2, 2); fields ``perimeter``, ``orientation``
            (and ``orientation_<name>``), ``energy``, ``t1_rate`` (T1s per cell per unit
            (Hencky) strain), ``transient_strain`` (strain at the window start),
            ``window_samples``.
        """
        if flow.rate == 0 or flow.frequency is not None or isinstance(flow, FlowHistory):
            raise ValueError("steady_state needs a steady flow with a nonzero shear rate")
        if not (np.isfinite(strain) and strain > 0):
            raise ValueError(f"strain must be a finite number > 0, got {strain!r}")
        if int(n) != n or n < 20:
            raise ValueError(f"n must be an integer >= 20, got {n!r}")
        times = np.linspace(0.0, strain / abs(flow.rate), int(n))
        if checkpoint is not None:
            path = Path(checkpoint)
            checkpoint = path.with_name(f"{path.stem}.rate{flow.rate:.6g}{path.suffix}")
        response = self.respond(
            flow, times, progress=progress, checkpoint=checkpoint, **run_options
        )
        extension = np.asarray(flow.shape, dtype=float).tolist() == EXTENSION_PATTERN
        start = steady_window(response.first_normal_stress_difference if extension
                              else response.shear_stress)
        window = slice(start, None)
        sig, sig_err = window_mean(response.stress[window])
        t1 = response["t1_count"]
        gamma = response.strain
        fields = {
            name: response[name][window].mean(axis=0)
            for name in ("perimeter", "energy", "orientation")
            + tuple(f"orientation_{o}" for o in ORIENTATIONS)
        }
        fields.update(
            t1_rate=np.asarray(
                (t1[-1] - t1[start]) / (abs(gamma[-1] - gamma[start]) * self.n_cells)
            ),
            transient_strain=np.asarray(abs(gamma[start])),
            window_samples=np.asarray(float(n - start)),
        )
        return SteadyState(stress=sig, fields=fields, stress_error=sig_err, method="simulation")
