"""Maxwell model with the paper's strain-driven fluidity: the tissue model at fixed ``p - p0``."""

from __future__ import annotations

import numpy as np

from rheoframe.constitutive.fields import Parameter, Scalar, SymmetricTensor
from rheoframe.constitutive.model import ConstitutiveModel

__all__ = ["FluidityMaxwell", "fluidity_drive"]


def fluidity_drive(rate, beta, tau0):
    """Steady fluidity ``f(gd) = beta gd / (1 + tau0 gd / 2)`` (1/time); symbolic or numeric."""
    return beta * rate / (1 + tau0 * rate / 2)


class FluidityMaxwell(ConstitutiveModel):
    """Upper-convected Maxwell model whose relaxation rate is a strain-driven fluidity.

    ``sigma^nabla = 2 D - a sigma``, ``da/dt = gd (f(gd) - a)``, stress ``G sigma``.
    Its flow curve is ``Sigma = (G / beta)(1 + tau0 gd / 2)``: a yield stress ``G / beta``.
    """

    orientation = SymmetricTensor("orientation tensor sigma, dimensionless")
    fluidity = Scalar("fluidity a, 1/time", rate_scaled=True)
    modulus = Parameter(1.0, "modulus G = C (p - p0), stress", lower=0.0)
    tau0 = Parameter(1.0, "microscopic time tau_0, time", lower=0.0, closed="lower")
    beta = Parameter(2.0, "fluidity gain beta, dimensionless", lower=0.0)

    @staticmethod
    def evolution(state, par, kin):
        """Evolution: ``sigma`` relaxed at the fluidity ``a``, ``a`` driven to ``f(gd)``."""
        return {
            "orientation": 2 * kin.D - state.fluidity * state.orientation,
            "fluidity": kin.rate * (fluidity_drive(kin.rate, par.beta, par.tau0) - state.fluidity),
        }

    @staticmethod
    def stress(state, par):
        """Stress ``G sigma``."""
        return par.modulus * state.orientation

    def rest_state(self):
        """Rest state: no orientation, zero fluidity."""
        return {"orientation": np.zeros((2, 2)), "fluidity": 0.0}

    def closed_form_steady(self, kind: str, rates: np.ndarray):
        """Exact steady states.

        Simple shear: ``a = f(gd)``, ``sxy = gd / a``, ``sxx = 2 sxy^2``, ``syy = 0``.
        Planar extension at ``e``: ``a = f(2e)``, ``sxx = 2e / (a - 2e)``,
        ``syy = -2e / (a + 2e)``, ``sxy = 0``; ``ValueError`` at and past the divergence
        ``a = 2e``, i.e. ``e >= (beta - 1) / tau0``.
        """
        rates = np.asarray(rates, dtype=float)
        if kind == "simple_shear":
            sigma, a = _steady_orientation(rates, self.beta, self.tau0)
        elif kind == "planar_extension":
            sigma, a = _steady_extension(rates, self.beta, self.tau0, type(self).__name__)
        else:
            return None
        return self.modulus * sigma, {"orientation": sigma, "fluidity": a}


def _steady_orientation(rates: np.ndarray, beta: float, tau0: float):
    """Steady orientation tensor ``(n, 2, 2)`` and fluidity ``(n,)`` in simple shear."""
    a = fluidity_drive(rates, beta, tau0)
    sxy = (1 + tau0 * rates / 2) / beta
    sigma = np.zeros((rates.size, 2, 2))
    sigma[:, 0, 1] = sigma[:, 1, 0] = sxy
    sigma[:, 0, 0] = 2 * sxy**2
    return sigma, a


def _steady_extension(rates: np.ndarray, beta: float, tau0: float, model: str):
    """Steady orientation tensor ``(n, 2, 2)`` and fluidity ``(n,)`` in planar extension.

    With ``b = f(2e) / (2e) = beta / (1 + tau0 e)`` the steady stretch is
    ``sxx = 1 / (b - 1)``, ``syy = -1 / (b + 1)``: it depends on ``e`` only through ``b`` and
    diverges at ``b = 1``, the critical rate ``(beta - 1) / tau0``.  Raises ``ValueError``
    naming the first rate at or past it (``model`` names the model in the message).
    """
    b = beta / (1 + tau0 * rates)
    if np.any(b <= 1):
        critical = max(beta - 1.0, 0.0) / tau0 if tau0 > 0 else 0.0
        raise ValueError(f"{model} has no steady planar_extension at rate "
                         f"{rates[b <= 1][0]:g}: the stretch sxx = 1/(b - 1), "
                         f"b = beta/(1 + tau0 e), is past its divergence at the critical rate "
                         f"(beta - 1)/tau0 = {critical:g}")
    sigma = np.zeros((rates.size, 2, 2))
    sigma[:, 0, 0] = 1 / (b - 1)
    sigma[:, 1, 1] = -1 / (b + 1)
    return sigma, 2 * rates * b
