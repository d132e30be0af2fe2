"""Explicit scales between a model's units and the data's units.

The vertex model and the continuum model measure the same things in different units.  The
fit makes every conversion an explicit parameter, fitted or fixed, and reports it:

- the **stress scale** is the model's own modulus ``C`` (``Sigma = C (p - p0) sigma``);
- the **time scale** is the model's microscopic time ``tau0`` (rates and ``tau_p`` in the
  data's time units; ``tau_p / tau0`` is the dimensionless value the paper quotes);
- the **orientation scale** ``orientation_scale`` (below) multiplies every predicted
  ``orientation_*`` column: the data's shape tensor is ``orientation_scale * sigma``.  It
  converts the vertex model's cell shape tensor normalisation to the continuum one (about 5
  for the paper's ``(1/nu_c) sum l t t`` against ``lim sigma_xy = 1/beta``); it is 1 when the
  vertex run already uses a normalisation consistent with the continuum model.

A scale that is not varied is fixed (at 1 unless ``fixed`` says otherwise), never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rheoframe.constitutive.fields import Parameter

__all__ = ["ObservationScale", "SCALES"]


@dataclass(frozen=True)
class ObservationScale:
    """A factor applied to predicted columns whose names start with ``prefix``.

    Attributes
    ----------
    parameter : Parameter
        Name, default, allowed range and meaning of the factor.
    prefix : str
        Column-name prefix the factor applies to.
    """

    parameter: Parameter
    prefix: str

    def apply(self, columns: dict[str, np.ndarray], value: float) -> dict[str, np.ndarray]:
        """Columns with the matching ones multiplied by ``value``."""
        return {k: (v * value if k.startswith(self.prefix) else v) for k, v in columns.items()}


def _scale(name: str, prefix: str, description: str) -> ObservationScale:
    par = Parameter(1.0, description, lower=0.0)
    par.__set_name__(None, name)
    return ObservationScale(par, prefix)


#: Scales a fit may vary or fix, by parameter name.
SCALES = {
    "orientation_scale": _scale("orientation_scale", "orientation",
                                "data orientation / model orientation, dimensionless"),
}
