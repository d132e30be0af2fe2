"""Linear response of a continuum model about its rest state: ``G*(w)`` from the Jacobian.

Linearising the derived time-clock equations about the rest state with the signed rate as
the input, ``y' = A y + B gd(t)``, gives ``G*(w) = i w grad(Sigma_xy) (i w I - A)^-1 B``
exactly.  ``B`` is the central difference of the right-hand side in the rate, which keeps
the part odd in ``gd`` and drops the ``|gd|``-driven terms: those shift the state at
``O(gamma0)`` with no first harmonic, so they change the first-harmonic stress only at
``O(gamma0^2)``.  This is the small-amplitude limit that
:class:`~rheoframe.protocols.Oscillatory` must reach, computed independently of it.
"""

from __future__ import annotations

import numpy as np

from rheoframe.constitutive.codegen import parameter_vector
from rheoframe.flow import Flow
from rheoframe.solving.bind import bind

__all__ = ["linear_moduli"]


def linear_moduli(model, frequencies) -> tuple[np.ndarray, np.ndarray]:
    """Storage and loss moduli ``G'(w)``, ``G''(w)`` in the linear limit.

    Parameters
    ----------
    model : ConstitutiveModel
    frequencies : array_like, shape (n,)
        Angular frequencies ``> 0`` (rad/time).

    Returns
    -------
    storage, loss : ndarray, shape (n,)
        In units of the model's stress per unit strain.
    """
    w = np.atleast_1d(np.asarray(frequencies, dtype=float))
    if not np.all(np.isfinite(w) & (w > 0)):
        raise ValueError("frequencies must be finite and > 0")
    flow = Flow.simple_shear(0.0)
    bound = bind(model, flow, clock="time", prune=False)
    system, y0, c0 = bound.system, bound.y0, bound.constants
    params = model.parameters
    m = system.size
    A = np.empty((m, m))
    system.jacobian(y0, c0, A)
    h = 1e-7
    fp, fm = np.empty(m), np.empty(m)
    system.rhs(y0, parameter_vector(system, params, Flow.simple_shear(h)), fp)
    system.rhs(y0, parameter_vector(system, params, Flow.simple_shear(-h)), fm)
    B = (fp - fm) / (2 * h)
    grad = np.empty(m)
    sp, sm = np.empty((2, 2)), np.empty((2, 2))
    for j in range(m):
        step = 1e-6 * max(1.0, abs(y0[j]))
        e = np.zeros(m)
        e[j] = step
        system.stress(y0 + e, c0, sp)
        system.stress(y0 - e, c0, sm)
        grad[j] = (sp[0, 1] - sm[0, 1]) / (2 * step)
    G = np.array([1j * wk * grad @ np.linalg.solve(1j * wk * np.eye(m) - A, B) for wk in w])
    return G.real, G.imag
