"""Athermal quasistatic shear: affine strain step, FIRE relaxation (with T1s), measure.

The ``gd -> 0`` limit without the cost of a vanishing-rate dynamics (Huang et al.,
PRL 128, 178001 (2022), used strain steps of 0.002).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow
from rheoframe.validation import Integer, Real

from .dynamics import VertexRunError
from .fire import affine_shear, minimize
from .model import VertexModel
from .observables import ORIENTATIONS, measure
from .run import PROGRESS_SECONDS

__all__ = ["QuasistaticShear"]


@dataclass(frozen=True)
class QuasistaticShear:
    """Quasistatic simple shear to ``strain`` in steps of ``step``.

    Parameters
    ----------
    strain : float
        Final strain (> 0).
    step : float
        Strain increment per affine step (> 0, at most ``strain``).
    ftol : float
        FIRE force tolerance after each step (> 0).
    max_steps : int
        FIRE iteration limit per strain step (>= 1).
    """

    strain: float
    step: float = 0.002
    ftol: float = 1e-8
    max_steps: int = 100_000

    def __post_init__(self) -> None:
        object.__setattr__(self, "strain", Real(0.0)("strain", self.strain))
        object.__setattr__(self, "step", Real(0.0, self.strain, closed="upper")("step",
                                                                                 self.step))
        object.__setattr__(self, "ftol", Real(0.0)("ftol", self.ftol))
        object.__setattr__(self, "max_steps", Integer(1)("max_steps", self.max_steps))
        if not np.isfinite(self.strain / self.step):
            raise ValueError(f"strain / step = {self.strain:g} / {self.step:g} overflows: the "
                             f"number of strain steps must be finite")

    def run(self, material: VertexModel, progress: bool = False) -> Response:
        """Shear ``material``'s rest state quasistatically; one output per strain step.

        Returns
        -------
        Response
            As :meth:`VertexModel.respond`, with ``time`` all NaN (there is no time) and an
            extra field ``converged`` (1.0 where FIRE reached ``ftol``).

        Raises
        ------
        NonFiniteStateError
            If FIRE meets NaN or inf forces; its ``partial`` attribute (see
            :class:`~rheoframe.models.vertex.dynamics.VertexRunError`) holds the strain steps
            done, or None if there were none.
        """
        n = int(round(self.strain / self.step))
        system = material.system()
        rows: list[dict] = []
        t1_count = steps = 0
        try:
            for k in tqdm(range(n + 1), disable=not progress, desc="quasistatic shear",
                          mininterval=PROGRESS_SECONDS):
                if k > 0:
                    affine_shear(system, self.strain * k / n - system.tissue.strain)
                result = minimize(system, self.ftol, 0.0, self.max_steps)
                t1_count += result.n_t1
                steps += result.steps
                obs = measure(system, material.orientation)
                obs.update(
                    t1_count=t1_count,
                    steps=steps,
                    converged=float(result.converged),
                )
                rows.append(obs)
        except VertexRunError as exc:
            if rows:
                exc.partial = self._response(material, rows, n, steps, partial=True,
                                             error=f"{type(exc).__name__}: {exc}")
            raise
        return self._response(material, rows, n, steps)

    def _response(self, material: VertexModel, rows: list[dict], n: int, steps: int,
                  **info) -> Response:
        """The :class:`Response` of the first ``len(rows)`` of the ``n + 1`` strain steps."""
        names = ("perimeter", "orientation", "t1_count", "energy", "steps", "paper_stress")
        names += tuple(f"orientation_{name}" for name in ORIENTATIONS)
        done = len(rows)
        return Response(
            stress=np.array([r["stress"] for r in rows]),
            fields={k: np.array([r[k] for r in rows]) for k in (*names, "converged")},
            parameters=dict(material.parameters, qs_step=self.step, qs_ftol=self.ftol),
            model="VertexModel",
            flow=Flow.simple_shear(0.0).to_dict(),
            info={"protocol": "QuasistaticShear", "strain": self.strain, "fire_steps": steps,
                  **info},
            time=np.full(done, np.nan),
            strain=self.strain * np.arange(done) / n,
        )
