"""The tissue constitutive model of Fielding, Cochran, Huang, Bi & Marchetti.

State: cell perimeter (shape index) ``p``, orientation tensor ``sigma``, fluidity ``a``::

    dp/dt       = gd - (p - p0)(p - p0* - alpha sigma:sigma) / tau_p
    sigma^nabla = 2 D - a sigma
    da/dt       = gd (f(gd) - a),      f(gd) = beta gd / (1 + tau0 gd / 2)
    Sigma       = C (p - p0)(sigma - tr(sigma) I / 2)

with ``gd = sqrt(2 D:D)``.  Defaults are the paper's fit (C=1, tau0=1, p0*=3.85,
alpha=0.36, beta=2, tau_p=0.1); ``p0`` is required.
"""

from __future__ import annotations

import numpy as np

from rheoframe.constitutive.fields import Parameter, Scalar, SymmetricTensor
from rheoframe.constitutive.model import ConstitutiveModel
from rheoframe.constitutive.tensor import deviator, double_dot, positive_definite

from .fluidity import _steady_extension, _steady_orientation, fluidity_drive

__all__ = ["TissueModel"]


class TissueModel(ConstitutiveModel):
    """Continuum model of confluent tissue: shape-driven rigidity plus T1 plasticity."""

    perimeter = Scalar("mean cell shape index p, dimensionless", reference="p0",
                       nonnegative=True)
    orientation = SymmetricTensor("tissue orientation tensor sigma, dimensionless")
    fluidity = Scalar("fluidity a, 1/time", rate_scaled=True)

    C = Parameter(1.0, "modulus scale C, stress", lower=0.0)
    tau0 = Parameter(1.0, "microscopic time tau_0, time", lower=0.0, closed="lower")
    p0 = Parameter(None, "target cell shape index p0, dimensionless", lower=0.0)
    p0_star = Parameter(3.85, "zero-shear rigidity transition p0*, dimensionless", lower=0.0)
    alpha = Parameter(0.36, "perimeter-orientation coupling alpha, dimensionless", lower=0.0,
                      closed="lower")
    beta = Parameter(2.0, "fluidity gain beta, dimensionless", lower=0.0)
    tau_p = Parameter(0.1, "perimeter relaxation time tau_p, time", lower=0.0)

    @staticmethod
    def evolution(state, par, kin):
        """Evolution laws of ``p``, ``sigma`` and ``a`` (see the module docstring)."""
        p, sigma, a = state.perimeter, state.orientation, state.fluidity
        target = par.p0_star + par.alpha * double_dot(sigma, sigma)
        return {
            "perimeter": kin.rate - (p - par.p0) * (p - target) / par.tau_p,
            "orientation": 2 * kin.D - a * sigma,
            "fluidity": kin.rate * (fluidity_drive(kin.rate, par.beta, par.tau0) - a),
        }

    @staticmethod
    def stress(state, par):
        """Stress ``Sigma = C (p - p0) dev(sigma)``."""
        return par.C * (state.perimeter - par.p0) * deviator(state.orientation)

    def rest_state(self):
        """Zero-shear steady state: ``p = max(p0, p0*)`` (the stable fixed point)."""
        return {"perimeter": max(self.p0, self.p0_star), "orientation": np.zeros((2, 2)),
                "fluidity": 0.0}

    def check_initial(self, state: dict) -> None:
        """``p >= min(p0, p0*)`` (below it ``p`` runs away in finite time), ``a >= 0``,
        ``sigma + I`` positive definite.
        """
        p_min = min(self.p0, self.p0_star)
        if state["perimeter"] < p_min:
            raise ValueError(f"initial perimeter = {state['perimeter']:g} is below "
                             f"min(p0, p0_star) = {p_min:g}: it would run away in finite time")
        if state["fluidity"] < 0:
            raise ValueError(f"initial fluidity = {state['fluidity']:g} must be >= 0")
        if not positive_definite(np.asarray(state["orientation"]) + np.eye(2)):
            raise ValueError("initial orientation + identity must be positive definite")

    @property
    def modulus(self) -> float:
        """Zero-shear linear modulus ``G0 = C (p0* - p0)`` for ``p0 < p0*``, else 0."""
        return self.C * max(self.p0_star - self.p0, 0.0)

    @property
    def yield_stress(self) -> float:
        """Dynamic yield stress ``C (p0** - p0) / beta`` for ``p0 < p0**``, else 0, with
        ``p0** = p0* + alpha (2/beta^2 + 4/beta^4)``.
        """
        p0_2star = self.p0_star + self.alpha * (2 / self.beta**2 + 4 / self.beta**4)
        return self.C * max(p0_2star - self.p0, 0.0) / self.beta

    def closed_form_steady(self, kind: str, rates: np.ndarray):
        """Exact steady states; ``p`` is the larger root of ``(p - p0)(p - P) = tau_p gd``
        with ``P = p0* + alpha sigma:sigma`` and ``gd`` the invariant rate.

        Simple shear: ``a = f``, ``sxy = (1 + tau0 gd/2)/beta``, ``sxx = 2 sxy^2``.
        Planar extension at ``e`` (``gd = 2e``): ``a = f(2e)``, ``sxx = 2e / (a - 2e)``,
        ``syy = -2e / (a + 2e)``; ``ValueError`` at and past the divergence
        ``e >= (beta - 1) / tau0``.
        """
        rates = np.asarray(rates, dtype=float)
        if kind == "simple_shear":
            sigma, a = _steady_orientation(rates, self.beta, self.tau0)
            gd = rates
        elif kind == "planar_extension":
            sigma, a = _steady_extension(rates, self.beta, self.tau0, type(self).__name__)
            gd = 2 * rates
        else:
            return None
        d = self.p0_star + self.alpha * np.sum(sigma**2, axis=(1, 2)) - self.p0   # P - p0
        root = np.sqrt(d**2 + 4 * self.tau_p * gd)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.where(d > 0, (d + root) / 2, 2 * self.tau_p * gd / (root - d))
        q = np.where((d <= 0) & (gd == 0), 0.0, q)
        stress = self.C * q[:, None, None] * (sigma - 0.5 * np.trace(sigma, axis1=1, axis2=2)
                                              [:, None, None] * np.eye(2))
        return stress, {"perimeter": self.p0 + q, "orientation": sigma, "fluidity": a}
