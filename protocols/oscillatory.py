"""Strain-controlled oscillatory shear (SAOS and LAOS) and frequency/amplitude sweeps.

``gamma(t) = g0 sin(w t)``: the signed rate ``g0 w cos(w t)`` drives the orientation, its
magnitude drives the perimeter and the fluidity.  The periodic state is found by Newton
shooting on the one-period map (finite-difference monodromy matrix), which costs a few
dozen periods however slowly the transient decays (strain-driven fluidity relaxes over a
strain of order one, i.e. ``~1/(4 g0)`` periods); it is then verified by integrating two
more periods and reporting their difference.  The last period is analysed by
:func:`rheoframe.laos.analyse_oscillation`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from rheoframe.flow import Flow
from rheoframe.laos import OscillationAnalysis, analyse_oscillation
from rheoframe.material import restartable
from rheoframe.response import Response
from rheoframe.solvers import Rosenbrock, SolverError

__all__ = ["Oscillatory", "OscillatoryResult", "FrequencySweep", "AmplitudeSweep",
           "SweepResult"]

_SHOOTING_SOLVER = Rosenbrock(rtol=1e-10)


@dataclass(frozen=True)
class OscillatoryResult:
    """The periodic response: the last period and its analysis.

    Attributes
    ----------
    response : Response
        One period of the periodic state (time from the start of the oscillation).
    analysis : OscillationAnalysis
        ``G'``, ``G''``, harmonics, Chebyshev and Lissajous moduli.
    periodicity : float
        ``max |S_k+1 - S_k| / max |S_k|`` between the last two periods (shear stress).
    periods : int
        Periods integrated in all (transient, shooting, verification).
    """

    response: Response
    analysis: OscillationAnalysis
    periodicity: float
    periods: int

    @property
    def storage_modulus(self) -> float:
        return self.analysis.storage_modulus

    @property
    def loss_modulus(self) -> float:
        return self.analysis.loss_modulus


def _state_vector(fields: dict, index: int) -> np.ndarray:
    parts = []
    for v in fields.values():
        x = v[index]
        parts.append([x] if np.ndim(x) == 0 else [x[0, 0], x[0, 1], x[1, 1]])
    return np.concatenate(parts).astype(float)


def _reflection(template: dict) -> np.ndarray:
    """Signs of the state vector's entries under ``y -> -y``: tensors' ``xy`` flip."""
    signs = []
    for v in template.values():
        signs += [1.0] if np.ndim(v[0]) == 0 else [1.0, -1.0, 1.0]
    return np.array(signs)


def _state_dict(template: dict, x: np.ndarray) -> dict:
    out, k = {}, 0
    for name, v in template.items():
        if np.ndim(v[0]) == 0:
            out[name] = float(x[k])
            k += 1
        else:
            out[name] = np.array([[x[k], x[k + 1]], [x[k + 1], x[k + 2]]])
            k += 3
    return out


@dataclass(frozen=True)
class Oscillatory:
    """Oscillatory shear ``gamma = amplitude sin(frequency t)`` until periodic.

    Parameters
    ----------
    amplitude : float
        Strain amplitude ``g0 > 0``.
    frequency : float
        Angular frequency ``w > 0`` (rad/time).
    cycles : int
        Periods integrated from rest before the periodic state is sought.
    points_per_cycle : int
        Outputs in the analysed period.
    tol : float
        Largest accepted period-to-period change of the shear stress (relative).
    method : {"shooting", "integrate"}
        Newton shooting (default), or plain integration until periodic (up to
        ``max_cycles``).  Either way the result is verified: the last two periods must
        agree to ``tol`` (after shooting, up to 10 more periods are integrated to polish it).
    max_cycles : int
        Period limit of ``method="integrate"``.
    """

    amplitude: float
    frequency: float
    cycles: int = 3
    points_per_cycle: int = 256
    tol: float = 1e-6
    method: str = "shooting"
    max_cycles: int = 20_000

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency"):
            x = getattr(self, name)
            if not (np.isfinite(x) and x > 0):
                raise ValueError(f"{name} = {x!r} must be a finite number > 0")
        if int(self.cycles) != self.cycles or self.cycles < 1:
            raise ValueError(f"cycles = {self.cycles!r} must be an integer >= 1")
        if self.points_per_cycle < 32:
            raise ValueError(f"points_per_cycle = {self.points_per_cycle!r} must be >= 32")
        if not 0 < self.tol < 1:
            raise ValueError(f"tol = {self.tol!r} must satisfy 0 < tol < 1")
        if self.method not in ("shooting", "integrate"):
            raise ValueError(f"method must be 'shooting' or 'integrate', got {self.method!r}")

    @property
    def flow(self) -> Flow:
        return Flow.oscillatory_shear(self.amplitude, self.frequency)

    @property
    def period(self) -> float:
        return 2 * np.pi / self.frequency

    def _period(self, material, state, k: int, n: int, solver) -> Response:
        """Period ``k`` from ``state`` (the flow is periodic: integrate over ``[0, T]`` from
        ``state``, report times from the start of the oscillation)."""
        times = self.period * np.linspace(0.0, 1.0, n)
        try:
            r = material.respond(self.flow, times, initial=state, solver=solver)
            return replace(r, time=times + k * self.period)
        except SolverError as exc:
            raise SolverError(f"Oscillatory(amplitude={self.amplitude:g}, "
                              f"frequency={self.frequency:g}) on {material!r}, period {k}: "
                              f"{exc}") from None

    def _half(self, material, x, template, n: int, solver):
        """The half-period map followed by the reflection ``y -> -y``: ``R P_half(x)``.

        ``gd(t + T/2) = -gd(t)`` and a frame-invariant model commutes with the reflection
        ``R`` (tensors' ``xy`` components change sign), so a fixed point of ``R P_half`` is
        periodic, and ``R`` turns the near-neutral mode of the orientation's mean (it relaxes
        at the fluidity, ~0 at small amplitude) into a well-conditioned one.
        """
        times = 0.5 * self.period * np.linspace(0.0, 1.0, n)
        try:
            r = material.respond(self.flow, times, initial=_state_dict(template, x),
                                 solver=solver)
        except SolverError as exc:
            raise SolverError(f"Oscillatory(amplitude={self.amplitude:g}, "
                              f"frequency={self.frequency:g}) on {material!r}, shooting: "
                              f"{exc}") from None
        flip = _reflection(template)
        path = np.array([_state_vector(r.fields, i) for i in range(n)]) * flip
        return path[-1], np.abs(path).max(axis=0)

    def _shoot(self, material, state, k: int, solver):
        """Newton on ``x -> R P_half(x) - x`` (see :meth:`_half`) in variables scaled by
        each component's size over the half period, with a finite-difference Jacobian.

        Directions along which ``R P_half - I`` is singular to within the integration's
        accuracy (modes that relax over more than ~1e6 periods: the fluidity at amplitudes
        below ~1e-6, a perimeter at ``p0 = p0*``) are left as the transient from rest left
        them: a Newton step there would only amplify the integration error.  An
        accelerator only: returns the best iterate; :meth:`run` verifies periodicity.
        """
        template = {name: [v] for name, v in state.items()}
        x = _state_vector(template, 0)
        free = np.flatnonzero(x != 0.0)          # identically-zero components stay zero
        halves, best, best_norm, stalls = 0, x, np.inf, 0
        for iteration in range(8):
            try:
                px, size = self._half(material, x, template, 17, solver)
            except ValueError:                   # a Newton step left the valid states
                if iteration == 0:
                    raise
                break
            halves += 1
            scale = np.maximum(np.maximum(size, np.abs(x)), 1e-300)[free]
            residual = (px - x)[free] / scale
            norm = np.abs(residual).max()
            stalls = 0 if norm < 0.5 * best_norm else stalls + 1
            if norm < best_norm:
                best, best_norm = px, norm
            if norm <= 1e-10 or stalls == 2:     # converged, or at the integration's accuracy
                break
            J = np.empty((free.size, free.size))
            for col, j in enumerate(free):
                dx = 1e-4 * scale[col]
                xp = x.copy()
                xp[j] += dx
                J[:, col] = (self._half(material, xp, template, 2, solver)[0] - px)[free] / (
                    scale * 1e-4)
                halves += 1
            U, sv, Vt = np.linalg.svd(J - np.eye(free.size))
            keep = sv > 1e-6
            step = Vt[keep].T @ ((U[:, keep].T @ -residual) / sv[keep])
            x = x.copy()
            x[free] += step * scale
        return _state_dict(template, best), (halves + 1) // 2

    def _run_once(self, material) -> OscillatoryResult:
        """For materials that cannot restart from a given state (simulations): one run of
        ``cycles`` periods; the last is analysed and compared with the one before."""
        n = int(self.points_per_cycle)
        times = self.period * np.arange(int(self.cycles) * n + 1) / n
        r = material.respond(self.flow, times)
        last, before = slice(-n - 1, None), slice(-2 * n - 1, -n)
        scale = np.abs(r.shear_stress[last]).max()
        change = np.abs(r.shear_stress[last] - r.shear_stress[before]).max() / scale
        if not change <= self.tol:
            raise SolverError(f"Oscillatory(amplitude={self.amplitude:g}, frequency="
                              f"{self.frequency:g}) on {material!r}: not periodic after "
                              f"{self.cycles} periods (change {change:.2e} > tol {self.tol:g})")
        analysis = analyse_oscillation(r.time[last], r.strain[last], r.shear_stress[last],
                                       frequency=self.frequency, amplitude=self.amplitude)
        return OscillatoryResult(r, analysis, change, int(self.cycles))

    def run(self, material, solver=None) -> OscillatoryResult:
        """Periodic response of ``material``; raises if it is not periodic to ``tol``.

        Materials whose ``respond`` takes no ``initial`` state (the vertex model) are run
        once for ``cycles`` periods (choose ``cycles`` and a ``tol`` that suits their noise).
        """
        if not restartable(material):
            if self.cycles < 2:
                raise ValueError("cycles must be >= 2 to check periodicity in a single run")
            return self._run_once(material)
        solver = _SHOOTING_SOLVER if solver is None else solver
        r = self._period(material, None, 0, 2, solver)
        k, periods = 1, 1
        state = {name: v[-1] for name, v in r.fields.items()}
        if self.method == "shooting":
            for k in range(1, int(self.cycles)):
                r = self._period(material, state, k, 2, solver)
                state = {name: v[-1] for name, v in r.fields.items()}
            k = int(self.cycles)
            periods = k
            state, used = self._shoot(material, state, k, solver)
            periods += used
        # verify (and, after shooting, polish by a few periods of plain integration)
        limit = self.max_cycles if self.method == "integrate" else periods + 12
        n = int(self.points_per_cycle) + 1
        first = self._period(material, state, k, n, solver)
        periods += 1
        while True:
            state = {name: v[-1] for name, v in first.fields.items()}
            second = self._period(material, state, k + 1, n, solver)
            periods += 1
            scale = np.abs(second.shear_stress).max()
            change = np.abs(second.shear_stress - first.shear_stress).max() / scale
            if change <= self.tol or periods >= limit:
                break
            first, k = second, k + 1
        if change > self.tol:
            raise SolverError(f"Oscillatory(amplitude={self.amplitude:g}, frequency="
                              f"{self.frequency:g}) on {material!r}: not periodic after "
                              f"{periods} periods (change {change:.2e} > tol {self.tol:g})")
        analysis = analyse_oscillation(second.time, second.strain, second.shear_stress,
                                       frequency=self.frequency, amplitude=self.amplitude)
        second.info["protocol"] = {"name": "Oscillatory", "amplitude": self.amplitude,
                                   "frequency": self.frequency, "periodicity": change,
                                   "periods": periods}
        return OscillatoryResult(second, analysis, change, periods)


@dataclass(frozen=True)
class SweepResult:
    """Moduli along a sweep.

    Attributes
    ----------
    axis : str
        ``"frequency"`` or ``"amplitude"``.
    values : ndarray, shape (n,)
        The swept values.
    results : list of OscillatoryResult
        One per value.
    """

    axis: str
    values: np.ndarray
    results: list = field(repr=False)

    @property
    def storage_modulus(self) -> np.ndarray:
        return np.array([r.analysis.storage_modulus for r in self.results])

    @property
    def loss_modulus(self) -> np.ndarray:
        return np.array([r.analysis.loss_modulus for r in self.results])

    def columns(self) -> dict[str, np.ndarray]:
        """Named columns: the axis, G', G'', I3/I1, e3/e1, v3/v1, Lissajous moduli."""
        a = [r.analysis for r in self.results]
        return {
            self.axis: self.values,
            "storage_modulus": self.storage_modulus,
            "loss_modulus": self.loss_modulus,
            "I3_over_I1": np.array([x.odd_intensity_ratios[0] for x in a]),
            "e3_over_e1": np.array([x.elastic_coefficients[1] / x.elastic_coefficients[0]
                                    for x in a]),
            "v3_over_v1": np.array([x.viscous_coefficients[1] / x.viscous_coefficients[0]
                                    for x in a]),
            "minimum_strain_modulus": np.array([x.minimum_strain_modulus for x in a]),
            "large_strain_modulus": np.array([x.large_strain_modulus for x in a]),
            "minimum_rate_viscosity": np.array([x.minimum_rate_viscosity for x in a]),
            "large_rate_viscosity": np.array([x.large_rate_viscosity for x in a]),
        }

    def to_dataframe(self):
        import pandas as pd

        return pd.DataFrame(self.columns())


@dataclass(frozen=True)
class FrequencySweep:
    """SAOS: :class:`Oscillatory` at fixed small ``amplitude`` over ``frequencies``."""

    frequencies: np.ndarray
    amplitude: float = 1e-3
    points_per_cycle: int = 128

    def run(self, material, solver=None) -> SweepResult:
        w = np.atleast_1d(np.asarray(self.frequencies, dtype=float))
        results = [Oscillatory(self.amplitude, wk, points_per_cycle=self.points_per_cycle
                               ).run(material, solver) for wk in w]
        return SweepResult("frequency", w, results)


@dataclass(frozen=True)
class AmplitudeSweep:
    """LAOS: :class:`Oscillatory` at fixed ``frequency`` over ``amplitudes``."""

    amplitudes: np.ndarray
    frequency: float = 1.0
    points_per_cycle: int = 256

    def run(self, material, solver=None) -> SweepResult:
        g = np.atleast_1d(np.asarray(self.amplitudes, dtype=float))
        results = [Oscillatory(gk, self.frequency, points_per_cycle=self.points_per_cycle
                               ).run(material, solver) for gk in g]
        return SweepResult("amplitude", g, results)
