"""Athermal quasistatic shear: affine strain step, FIRE relaxation (with T1s), measure.

The ``gd -> 0`` limit without the cost of a vanishing-rate dynamics (Huang et al.,
PRL 128, 178001 (2022), used strain steps of 0.002).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from rheoframe.flow import Flow
from rheoframe.response import Response

from .fire import affine_shear, minimize
from .model import VertexModel
from .observables import ORIENTATIONS, measure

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
        if not (np.isfinite(self.strain) and self.strain > 0):
            raise ValueError(f"strain must be > 0, got {self.strain!r}")
        if not (self.step > 0 and self.step <= self.strain):
            raise ValueError(f"step must be in (0, strain], got {self.step!r}")
        if not self.ftol > 0:
            raise ValueError(f"ftol must be > 0, got {self.ftol!r}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps!r}")

    def run(self, material: VertexModel, progress: bool = False) -> Response:
        """Shear ``material``'s rest state quasistatically; one output per strain step.

        Returns
        -------
        Response
            As :meth:`VertexModel.respond`, with ``time`` all NaN (there is no time) and an
            extra field ``converged`` (1.0 where FIRE reached ``ftol``).
        """
        n = int(round(self.strain / self.step))
        system = material.system()
        rows = []
        t1_count = steps = 0
        for k in tqdm(range(n + 1), disable=not progress, desc="quasistatic shear"):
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
        names = ("perimeter", "orientation", "t1_count", "energy", "steps", "paper_stress")
        names += tuple(f"orientation_{name}" for name in ORIENTATIONS)
        return Response(
            stress=np.array([r["stress"] for r in rows]),
            fields={k: np.array([r[k] for r in rows]) for k in (*names, "converged")},
            parameters=dict(material.parameters, qs_step=self.step, qs_ftol=self.ftol),
            model="VertexModel",
            flow=Flow.simple_shear(0.0).to_dict(),
            info={"protocol": "QuasistaticShear", "strain": self.strain, "fire_steps": steps},
            time=np.full(n + 1, np.nan),
            strain=self.strain * np.arange(n + 1) / n,
        )
