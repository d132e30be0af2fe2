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

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rheoframe.flow import Flow
from rheoframe.layout import StateLayout
from rheoframe.response import Response, Result
from rheoframe.solvers import Rosenbrock, SolverError
from rheoframe.validation import Choice, Integer, Real, RealArray

from .base import Protocol, check_material
from .step_strain import last_state

__all__ = ["Oscillatory", "OscillatoryResult", "FrequencySweep", "AmplitudeSweep",
           "SweepResult"]

_SHOOTING_SOLVER = Rosenbrock(rtol=1e-10)


def _analysis_class():
    from rheoframe.laos import OscillationAnalysis

    return OscillationAnalysis


def _summary(analysis) -> dict[str, float]:
    """The scalar moduli of one analysed oscillation, by column name."""
    e, v = analysis.elastic_coefficients, analysis.viscous_coefficients
    third = analysis.odd_intensity_ratios
    return {
        "storage_modulus": analysis.storage_modulus,
        "loss_modulus": analysis.loss_modulus,
        "I3_over_I1": float(third[0]) if third.size else float("nan"),
        "e3_over_e1": float(e[1] / e[0]) if e.size > 1 else float("nan"),
        "v3_over_v1": float(v[1] / v[0]) if v.size > 1 else float("nan"),
        "minimum_strain_modulus": analysis.minimum_strain_modulus,
        "large_strain_modulus": analysis.large_strain_modulus,
        "minimum_rate_viscosity": analysis.minimum_rate_viscosity,
        "large_rate_viscosity": analysis.large_rate_viscosity,
    }


def _analysis_payload(analysis, prefix: str):
    arrays, meta = {}, {}
    for f in dataclasses.fields(analysis):
        value = getattr(analysis, f.name)
        if isinstance(value, np.ndarray):
            arrays[f"{prefix}{f.name}"] = value
        else:
            meta[f.name] = list(value) if isinstance(value, tuple) else value
    return arrays, meta


def _analysis_restore(arrays, meta: dict, prefix: str):
    cls = _analysis_class()
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in meta:
            value = meta[f.name]
            values[f.name] = tuple(value) if isinstance(value, list) else value
        else:
            values[f.name] = arrays[f"{prefix}{f.name}"]
    return cls(**values)


@dataclass(frozen=True, eq=False)
class OscillatoryResult(Result):
    """The periodic response: the last period and its analysis.

    Attributes
    ----------
    response : Response
        One period of the periodic state (time from the start of the oscillation); for
        materials that cannot restart, the whole run of ``cycles`` periods (the last one
        analysed).
    analysis : OscillationAnalysis
        ``G'``, ``G''``, harmonics, Chebyshev and Lissajous moduli.
    periodicity : float
        ``max |S_k+1 - S_k| / max |S_k|`` between the last two periods (shear stress).
    periods : int
        Periods integrated in all (transient, shooting, verification).
    protocol : dict or None
        The protocol's ``to_dict()``.

    Notes
    -----
    :meth:`columns` are the period's time series (as :meth:`Response.columns`) followed by
    the scalar moduli of the analysis (``storage_modulus``, ``loss_modulus``,
    ``I3_over_I1``, ...), each repeated along the period so the table stays rectangular.
    """

    response: Response
    analysis: Any
    periodicity: float
    periods: int
    protocol: dict | None = None

    axis = "time"

    @property
    def parameters(self) -> dict[str, float]:
        """Model parameters of the run."""
        return self.response.parameters

    @property
    def model(self) -> str:
        """Model class name."""
        return self.response.model

    @property
    def info(self) -> dict:
        """Run information of the analysed period's response."""
        return self.response.info

    @property
    def time(self) -> np.ndarray:
        """Times of the analysed period, shape ``(n,)``."""
        return self.response.time

    @property
    def strain(self) -> np.ndarray:
        """Strain over the analysed period, shape ``(n,)``."""
        return self.response.strain

    @property
    def shear_stress(self) -> np.ndarray:
        """Shear stress over the analysed period, shape ``(n,)``."""
        return self.response.shear_stress

    @property
    def storage_modulus(self) -> float:
        """First-harmonic storage modulus ``G'`` (stress units)."""
        return self.analysis.storage_modulus

    @property
    def loss_modulus(self) -> float:
        """First-harmonic loss modulus ``G''`` (stress units)."""
        return self.analysis.loss_modulus

    def summary(self) -> dict[str, float]:
        """The scalar moduli by name (the columns of a sweep)."""
        return _summary(self.analysis)

    def columns(self) -> dict[str, np.ndarray]:
        """Named columns: the period's time series, then the scalar moduli (see Notes)."""
        cols = self.response.columns()
        n = self.response.time.size
        cols.update({k: np.full(n, v) for k, v in self.summary().items()})
        return cols

    def _payload(self, prefix: str):
        arrays, response_meta = self.response._payload(prefix + "response/")
        more, analysis_meta = _analysis_payload(self.analysis, prefix + "analysis/")
        arrays.update(more)
        return arrays, {"response": response_meta, "analysis": analysis_meta,
                        "periodicity": self.periodicity, "periods": self.periods,
                        "protocol": self.protocol}

    @classmethod
    def _restore(cls, arrays, meta: dict, prefix: str):
        return cls(Response._restore(arrays, meta["response"], prefix + "response/"),
                   _analysis_restore(arrays, meta["analysis"], prefix + "analysis/"),
                   meta["periodicity"], meta["periods"], meta.get("protocol"))


def _reflection(layout: StateLayout) -> np.ndarray:
    """Signs of the state vector's entries under ``y -> -y``: tensors' ``xy`` flip."""
    return np.array([-1.0 if v.component == "xy" else 1.0 for v in layout.variables])


@dataclass(frozen=True)
class Oscillatory(Protocol):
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
        Outputs in the analysed period (``>= 32``).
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

    rules = {"amplitude": Real(0.0), "frequency": Real(0.0), "cycles": Integer(1),
             "points_per_cycle": Integer(32), "tol": Real(0.0, 1.0),
             "method": Choice(("shooting", "integrate")), "max_cycles": Integer(1)}

    @property
    def flow(self) -> Flow:
        """The oscillatory shear flow ``gamma(t) = amplitude sin(frequency t)``."""
        return Flow.oscillatory_shear(self.amplitude, self.frequency)

    @property
    def period(self) -> float:
        """Period ``2 pi / frequency``, in time units."""
        return 2 * np.pi / self.frequency

    def _period(self, material, state, k: int, n: int, options: dict,
                span: float = 1.0) -> Response:
        """Period ``k`` (or its first ``span`` fraction) from ``state``: the flow is periodic,
        so it is integrated from ``t = 0`` and reported from ``t = k T``.
        """
        times = span * self.period * np.linspace(0.0, 1.0, n)
        where = f"period {k} (t = {k * self.period:.6g} to {(k + span) * self.period:.6g})"
        with self.failures(material, where):
            try:
                r = material.respond(self.flow, times, initial=state, **options)
            except ValueError as exc:
                if state is None:
                    raise
                # a state the integration itself produced was refused: a numerical failure
                raise SolverError(f"the state reached by integration was rejected: {exc}; "
                                  f"tighten the solver tolerances or use fewer, longer "
                                  f"steps (max_step)") from None
        return dataclasses.replace(r, time=times + k * self.period)

    def _half(self, material, x, layout: StateLayout, k: int, n: int, options: dict):
        """The half-period map followed by the reflection ``y -> -y``: ``R P_half(x)``, and
        each component's largest magnitude over the half period.

        ``gd(t + T/2) = -gd(t)`` and a frame-invariant model commutes with the reflection
        ``R`` (tensors' ``xy`` components change sign), so a fixed point of ``R P_half`` is
        periodic; ``R`` turns the near-neutral mode of the orientation's mean (it relaxes at
        the fluidity, ~0 at small amplitude) into a well-conditioned one.
        """
        r = self._period(material, layout.unpack(x), k, n, options, span=0.5)
        path = np.array([layout.pack({name: v[i] for name, v in r.fields.items()})
                         for i in range(n)]) * _reflection(layout)
        return path[-1], np.abs(path).max(axis=0)

    def _shoot(self, material, state, k: int, options: dict):
        """Newton on ``x -> R P_half(x) - x`` (see :meth:`_half`) in variables scaled by
        each component's size over the half period, with a finite-difference Jacobian.

        Directions along which ``R P_half - I`` is singular to within the integration's
        accuracy (modes that relax over ~1e6 periods or more: the fluidity at amplitudes
        below ~1e-6) are left as the transient from rest left them: a Newton step there
        would only amplify the integration error.  An accelerator only: returns the best
        iterate and the periods it cost; :meth:`run` verifies periodicity.
        """
        layout = StateLayout.of_state(state)
        x = layout.pack(state)
        free = np.flatnonzero(x != 0.0)          # identically-zero components stay zero
        halves, best, best_norm, stalls = 0, x, np.inf, 0
        for iteration in range(8):
            try:
                px, size = self._half(material, x, layout, k, 17, options)
            except (SolverError, ValueError):    # a Newton step left the valid states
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
            M = np.empty((free.size, free.size))
            for col, j in enumerate(free):
                xp = x.copy()
                xp[j] += 1e-4 * scale[col]
                M[:, col] = (self._half(material, xp, layout, k, 2, options)[0] - px)[free] / (
                    1e-4 * scale)
                halves += 1
            U, sv, Vt = np.linalg.svd(M - np.eye(free.size))
            keep = sv > 1e-6
            x = x.copy()
            x[free] += scale * (Vt[keep].T @ ((U[:, keep].T @ -residual) / sv[keep]))
        return layout.unpack(best), (halves + 1) // 2

    def _not_periodic(self, material, periods: int, change: float) -> SolverError:
        return SolverError(f"{self.describe()} on {material!r}: not periodic after "
                           f"{periods} periods (change {change:.2e} > tol {self.tol:g})")

    def _result(self, response: Response, change: float, periods: int,
                window: slice = slice(None)) -> OscillatoryResult:
        """Analyse ``response[window]`` (the last period) and record the protocol."""
        from rheoframe.laos import analyse_oscillation

        analysis = analyse_oscillation(response.time[window], response.strain[window],
                                       response.shear_stress[window],
                                       frequency=self.frequency, amplitude=self.amplitude)
        response = self.finish(response, periodicity=change, periods=periods)
        return OscillatoryResult(response, analysis, change, periods, self.to_dict())

    def _run_once(self, material, options: dict) -> OscillatoryResult:
        """For materials that cannot restart from a given state (simulations): one run of
        ``cycles`` periods; the last is analysed and compared with the one before.
        """
        if self.cycles < 2:
            raise ValueError(f"cycles = {self.cycles} must be >= 2 to check periodicity in a "
                             f"single run ({type(material).__name__} cannot restart)")
        n = self.points_per_cycle
        times = self.period * np.arange(self.cycles * n + 1) / n
        with self.failures(material):
            r = material.respond(self.flow, times, **options)
        last, before = slice(-n - 1, None), slice(-2 * n - 1, -n)
        scale = np.abs(r.shear_stress[last]).max()
        change = np.abs(r.shear_stress[last] - r.shear_stress[before]).max() / scale
        if not change <= self.tol:
            raise self._not_periodic(material, self.cycles, change)
        return self._result(r, change, self.cycles, window=last)

    def run(self, material, **options) -> OscillatoryResult:
        """Periodic response of ``material``; raises if it is not periodic to ``tol``.

        ``options`` go to ``material.respond``; ``solver`` defaults to a tight Rosenbrock
        (``rtol = 1e-10``) for continuum models.  Materials that cannot restart from a
        given state (the vertex model) are run once for ``cycles`` periods (choose
        ``cycles`` and a ``tol`` that suits their noise).
        """
        check_material(self, material)
        if not material.capabilities.restart:
            return self._run_once(material, options)
        options = dict(options)
        if options.get("solver") is None:
            options["solver"] = _SHOOTING_SOLVER
        r = self._period(material, None, 0, 2, options)
        k, periods = 1, 1
        state = last_state(r)
        if self.method == "shooting":
            for k in range(1, self.cycles):
                r = self._period(material, state, k, 2, options)
                state = last_state(r)
            k = self.cycles
            periods = k
            state, used = self._shoot(material, state, k, options)
            periods += used
        # verify (and, after shooting, polish by a few periods of plain integration)
        limit = self.max_cycles if self.method == "integrate" else periods + 12
        n = self.points_per_cycle + 1
        first = self._period(material, state, k, n, options)
        periods += 1
        while True:
            state = last_state(first)
            second = self._period(material, state, k + 1, n, options)
            periods += 1
            scale = np.abs(second.shear_stress).max()
            change = np.abs(second.shear_stress - first.shear_stress).max() / scale
            if change <= self.tol or periods >= limit:
                break
            first, k = second, k + 1
        if not change <= self.tol:
            raise self._not_periodic(material, periods, change)
        return self._result(second, change, periods)


@dataclass(frozen=True, eq=False)
class SweepResult(Result):
    """Moduli along a sweep.

    Attributes
    ----------
    values : ndarray, shape (n,)
        The swept values.
    results : list of OscillatoryResult
        One per value.
    axis : str
        ``"frequency"`` or ``"amplitude"``.
    protocol : dict or None
        The sweep's ``to_dict()``.
    """

    values: np.ndarray
    results: list = field(repr=False)
    axis: str = "frequency"
    protocol: dict | None = None

    @property
    def parameters(self) -> dict[str, float]:
        """Model parameters (those of the first point)."""
        return self.results[0].parameters

    @property
    def model(self) -> str:
        """Model class name."""
        return self.results[0].model

    @property
    def info(self) -> dict:
        """Periods integrated and periodicity reached, per point."""
        return {"periods": [r.periods for r in self.results],
                "periodicity": [r.periodicity for r in self.results]}

    def __getattr__(self, name: str):
        if name in ("frequency", "amplitude") and name == self.__dict__.get("axis"):
            return self.values
        raise AttributeError(f"SweepResult has no attribute {name!r}")

    @property
    def storage_modulus(self) -> np.ndarray:
        """Storage modulus ``G'`` per point, shape ``(n,)`` (stress units)."""
        return np.array([r.analysis.storage_modulus for r in self.results])

    @property
    def loss_modulus(self) -> np.ndarray:
        """Loss modulus ``G''`` per point, shape ``(n,)`` (stress units)."""
        return np.array([r.analysis.loss_modulus for r in self.results])

    def columns(self) -> dict[str, np.ndarray]:
        """Named columns: the axis, G', G'', I3/I1, e3/e1, v3/v1, Lissajous moduli."""
        rows = [r.summary() for r in self.results]
        out = {self.axis: np.asarray(self.values)}
        out.update({k: np.array([row[k] for row in rows]) for k in rows[0]})
        return out

    def _payload(self, prefix: str):
        arrays = {f"{prefix}values": np.asarray(self.values)}
        metas = []
        for i, r in enumerate(self.results):
            more, meta = r._payload(f"{prefix}results/{i}/")
            arrays.update(more)
            metas.append(meta)
        return arrays, {"axis": self.axis, "results": metas, "protocol": self.protocol}

    @classmethod
    def _restore(cls, arrays, meta: dict, prefix: str):
        results = [OscillatoryResult._restore(arrays, m, f"{prefix}results/{i}/")
                   for i, m in enumerate(meta["results"])]
        return cls(arrays[f"{prefix}values"], results, meta["axis"], meta.get("protocol"))


@dataclass(frozen=True)
class FrequencySweep(Protocol):
    """SAOS: :class:`Oscillatory` at fixed small ``amplitude`` over ``frequencies``.

    Parameters
    ----------
    frequencies : array_like, shape (n,)
        Angular frequencies ``> 0`` (rad/time), ``n >= 1``.
    amplitude : float
        Strain amplitude ``> 0``.
    points_per_cycle : int
        Outputs per analysed period (``>= 32``).
    """

    frequencies: np.ndarray
    amplitude: float = 1e-3
    points_per_cycle: int = 128

    rules = {"frequencies": RealArray(0.0), "amplitude": Real(0.0),
             "points_per_cycle": Integer(32)}
    axes = ("frequency",)
    axis_setting = "frequencies"

    def run(self, material, **options) -> SweepResult:
        """One :class:`Oscillatory` per frequency; ``options`` as there."""
        check_material(self, material)
        results = [Oscillatory(self.amplitude, float(w), points_per_cycle=self.points_per_cycle
                               ).run(material, **options) for w in self.frequencies]
        return SweepResult(np.array(self.frequencies), results, "frequency", self.to_dict())


@dataclass(frozen=True)
class AmplitudeSweep(Protocol):
    """LAOS: :class:`Oscillatory` at fixed ``frequency`` over ``amplitudes``.

    Parameters
    ----------
    amplitudes : array_like, shape (n,)
        Strain amplitudes ``> 0``, ``n >= 1``.
    frequency : float
        Angular frequency ``> 0`` (rad/time).
    points_per_cycle : int
        Outputs per analysed period (``>= 32``).
    """

    amplitudes: np.ndarray
    frequency: float = 1.0
    points_per_cycle: int = 256

    rules = {"amplitudes": RealArray(0.0), "frequency": Real(0.0),
             "points_per_cycle": Integer(32)}
    axes = ("amplitude",)
    axis_setting = "amplitudes"

    def run(self, material, **options) -> SweepResult:
        """One :class:`Oscillatory` per amplitude; ``options`` as there."""
        check_material(self, material)
        results = [Oscillatory(float(g), self.frequency, points_per_cycle=self.points_per_cycle
                               ).run(material, **options) for g in self.amplitudes]
        return SweepResult(np.array(self.amplitudes), results, "amplitude", self.to_dict())
