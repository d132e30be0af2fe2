"""Upper-convected Maxwell (UCM): the linear viscoelastic baseline."""

from __future__ import annotations

import numpy as np

from rheoframe.constitutive.fields import Parameter, SymmetricTensor
from rheoframe.constitutive.model import ConstitutiveModel
from rheoframe.flow import Flow

__all__ = ["Maxwell"]


class Maxwell(ConstitutiveModel):
    """Upper-convected Maxwell model.

    ``sigma^nabla = 2 D - sigma / lambda``, stress ``G sigma``; ``c = sigma + I`` is the
    conformation tensor.  Units: ``G`` stress, ``lambda`` time.
    """

    orientation = SymmetricTensor("elastic strain (conformation minus identity), dimensionless")
    modulus = Parameter(1.0, "shear modulus G, stress", lower=0.0)
    relaxation_time = Parameter(1.0, "relaxation time lambda, time", lower=0.0)

    @staticmethod
    def evolution(state, par, kin):
        """Upper-convected Maxwell law ``sigma^nabla = 2 D - sigma / lambda``."""
        return {"orientation": 2 * kin.D - state.orientation / par.relaxation_time}

    @staticmethod
    def stress(state, par):
        """Stress ``G sigma``."""
        return par.modulus * state.orientation

    def rest_state(self):
        """Rest state: no orientation."""
        return {"orientation": np.zeros((2, 2))}

    def closed_form_steady(self, kind: str, rates: np.ndarray):
        """Exact steady state: ``L S + S L^T - S/lambda = -2 D`` solved per rate."""
        rates = np.asarray(rates, dtype=float)
        shape = np.asarray(Flow.of_kind(kind, 1.0).shape, dtype=float)
        lam = self.relaxation_time
        basis = np.eye(4).reshape(4, 2, 2)
        sigma = np.empty((rates.size, 2, 2))
        for n, r in enumerate(rates):
            L = r * shape
            A = np.stack([(L @ S + S @ L.T - S / lam).ravel() for S in basis], axis=1)
            try:
                sigma[n] = np.linalg.solve(A, -(L + L.T).ravel()).reshape(2, 2)
            except np.linalg.LinAlgError:
                sigma[n] = np.nan
            if not np.linalg.eigvalsh(sigma[n] + np.eye(2)).min() > 0:
                critical = "" if kind != "planar_extension" else (
                    f" (critical rate 1/(2 relaxation_time) = {0.5 / lam:g})")
                raise ValueError(f"Maxwell has no steady {kind} at rate {r:g}: "
                                 f"rate * relaxation_time = {r * lam:g} is past the "
                                 f"divergence{critical}")
        return self.modulus * sigma, {"orientation": sigma}
