"""The vertex model as a :class:`~rheoframe.material.Material`: simulation behind ``respond``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from rheoframe.flow import Flow, FlowHistory
from rheoframe.material import Material, SteadyState
from rheoframe.response import Response

from .fire import FireResult, minimize
from .parameters import VertexParameters
from .run import run_shear
from .system import System
from .tiling import Tissue, random_tiling

__all__ = ["VertexModel"]


class VertexModel(Material):
    """2D vertex model of a confluent tissue, sheared with Lees-Edwards boundaries.

    The rest state is a periodic random Voronoi tiling (seeded), 50:50 bidisperse, relaxed
    by FIRE with T1 transitions at zero strain.  ``respond`` integrates the overdamped
    dynamics from it; stresses are in units of ``kA A0^2`` (``A0 = 1``), times in ``zeta / kA``.

    Parameters
    ----------
    p0 : float
        Target shape index ``P0_c / sqrt(A0_c)`` (> 0; transition near 3.85 for this tiling).
    n_cells : int
        Number of cells ``N_c`` (>= 16; the paper: 4096).
    seed : int
        Seed of the initial tiling (>= 0).
    relax_ftol : float
        Force tolerance of the rest-state relaxation (> 0).
    relax_etol : float
        Energy per cell below which the rest state counts as a zero-energy ground state
        (>= 0; reached above the transition).
    relax_max_steps : int
        FIRE iteration limit for the rest state (>= 1).
    **physics
        Further :class:`VertexParameters` (``k_area``, ``k_perimeter``, ``small_area``,
        ``large_area``, ``area_per_cell``, ``zeta``, ``l_c``, ``l_new``, ``dt_tilde``,
        ``dt_max``, ``dt``).

    Examples
    --------
    >>> model = VertexModel(p0=3.9, n_cells=16, seed=1)
    >>> model.parameters["n_cells"]
    16
    """

    def __init__(
        self,
        p0: float,
        n_cells: int = 256,
        seed: int = 0,
        *,
        relax_ftol: float = 1e-8,
        relax_etol: float = 1e-12,
        relax_max_steps: int = 200_000,
        **physics: float,
    ) -> None:
        if int(n_cells) != n_cells or n_cells < 16:
            raise ValueError(f"n_cells must be an integer >= 16, got {n_cells!r}")
        if int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        if not relax_ftol > 0:
            raise ValueError(f"relax_ftol must be > 0, got {relax_ftol!r}")
        if not relax_etol >= 0:
            raise ValueError(f"relax_etol must be >= 0, got {relax_etol!r}")
        if int(relax_max_steps) != relax_max_steps or relax_max_steps < 1:
            raise ValueError(f"relax_max_steps must be an integer >= 1, got {relax_max_steps!r}")
        self.physics = VertexParameters(p0=p0, **physics)
        self.n_cells = int(n_cells)
        self.seed = int(seed)
        self._relax = (float(relax_ftol), float(relax_etol), int(relax_max_steps))
        self._rest: tuple[Tissue, FireResult] | None = None

    @property
    def parameters(self) -> dict[str, float]:
        """All parameters by name (physics, ``n_cells``, ``seed``, relaxation settings)."""
        ftol, etol, max_steps = self._relax
        return dict(
            self.physics.to_dict(),
            n_cells=self.n_cells,
            seed=self.seed,
            relax_ftol=ftol,
            relax_etol=etol,
            relax_max_steps=max_steps,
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
        """Simulate simple shear switched on at ``t = 0`` from the rest state.

        Parameters
        ----------
        flow : Flow or FlowHistory
            Simple shear, at a constant rate, oscillatory (``gd(t) = rate cos(w t)``) or
            piecewise constant (a :class:`~rheoframe.flow.FlowHistory`, e.g. a strain ramp
            then rest); other velocity-gradient patterns raise ``ValueError``.
        times : ndarray, shape (n,)
            Increasing output times ``>= 0``.
        progress : bool
            Show a ``tqdm`` progress bar.
        checkpoint, checkpoint_interval, resume, callback
            See :func:`~rheoframe.models.vertex.run.run_shear`.
        **options
            Options of other materials (e.g. solver ``events``) are not supported and raise
            ``ValueError``.

        Returns
        -------
        Response
            ``stress`` (n, 2, 2); fields ``perimeter`` (mean shape index), ``orientation``
            (n, 2, 2, cell-averaged shape tensor), ``t1_count`` (cumulative), ``energy`` (per
            cell), ``steps`` (cumulative) and ``paper_stress`` (n, 2, 2, the paper's
            ``(1/N) sum F x`` form, equal to ``-(A_box / N_v) stress``).
        """
        if options:
            raise ValueError(f"VertexModel.respond does not support options {sorted(options)}")
        if np.asarray(flow.shape, dtype=float).tolist() != [[0.0, 1.0], [0.0, 0.0]]:
            raise ValueError(f"VertexModel supports only simple shear flows, got {flow.kind!r}")
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or times.size == 0 or times[0] < 0 or np.any(np.diff(times) <= 0):
            raise ValueError("times must be a non-empty increasing 1-D array with times[0] >= 0")
        tissue, relax = self.rest_state()
        system = System(tissue, self.physics)
        header = {"model": "VertexModel", "parameters": self.parameters, "flow": flow.to_dict()}
        schedule = ()
        if isinstance(flow, FlowHistory):
            schedule = tuple((float(end), f.rate)
                             for end, f in zip(flow.ends(), flow.segments, strict=True))
        records, info = run_shear(
            system,
            flow.segments[0].rate if schedule else flow.rate,
            times,
            header,
            schedule=schedule,
            progress=progress,
            checkpoint=checkpoint,
            checkpoint_interval=checkpoint_interval,
            resume=resume,
            callback=callback,
            frequency=flow.frequency or 0.0,
        )
        info["rest_state"] = {"converged": relax.converged, "fire_steps": relax.steps}
        return Response(
            stress=records["stress"],
            fields={
                k: records[k]
                for k in ("perimeter", "orientation", "t1_count", "energy", "steps", "paper_stress")
            },
            parameters=self.parameters,
            model="VertexModel",
            flow=flow.to_dict(),
            info=info,
            time=records["time"],
            strain=records["strain"],
        )

    def steady_state(
        self, flow: Flow, *, strain: float = 10.0, n: int = 201, progress: bool = False
    ) -> SteadyState:
        """Steady shear state measured from a startup run to ``strain``.

        The run is output at ``n`` equally spaced strains.  The transient is the longest
        leading stretch (at most the first half) whose removal leaves the running average of
        the shear stress within two standard errors of the second half's average; the steady
        values are averages over the rest, with standard errors from 5 block averages.

        Parameters
        ----------
        flow : Flow
            Simple shear with a nonzero rate.
        strain : float
            Total strain of the run (> 0).
        n : int
            Number of outputs (>= 20).
        progress : bool
            Show a progress bar.
        """
        if flow.rate == 0 or flow.frequency is not None:
            raise ValueError("steady_state needs a steady flow with a nonzero shear rate")
        if not strain > 0 or n < 20:
            raise ValueError(f"need strain > 0 and n >= 20, got strain={strain!r}, n={n!r}")
        times = np.linspace(0.0, strain / abs(flow.rate), n)
        response = self.respond(flow, times, progress=progress)
        start = _steady_start(response.shear_stress)
        window = slice(start, None)
        blocks = np.array_split(np.arange(start, n), 5)

        def mean_err(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            means = np.array([x[b].mean(axis=0) for b in blocks])
            return x[window].mean(axis=0), means.std(axis=0, ddof=1) / np.sqrt(len(blocks))

        sig, sig_err = mean_err(response.stress)
        t1 = response["t1_count"]
        gamma = response.strain
        return SteadyState(
            stress=sig,
            fields={
                "perimeter": np.asarray(response["perimeter"][window].mean()),
                "orientation": response["orientation"][window].mean(axis=0),
                "energy": np.asarray(response["energy"][window].mean()),
                "t1_rate": np.asarray(
                    (t1[-1] - t1[start]) / (abs(gamma[-1] - gamma[start]) * self.n_cells)
                ),
                "transient_strain": np.asarray(abs(gamma[start])),
            },
            stress_error=sig_err,
            method="simulation",
        )


def _steady_start(series: np.ndarray) -> int:
    """First index of the steady window of a time series (see ``steady_state``).

    ``start = n // 2`` always qualifies (its window is the second half itself).
    """
    n = series.size
    tail = series[n // 2 :]
    err = tail.std(ddof=1) / np.sqrt(5)
    return next(s for s in range(n // 2 + 1) if abs(series[s:].mean() - tail.mean()) <= 2 * err)
