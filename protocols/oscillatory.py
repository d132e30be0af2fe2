"""Strain-controlled oscillatory shear (SAOS and LAOS) and frequency/amplitude sweeps.

``gamma(t) = g0 sin(w t)``: the signed rate ``g0 w cos(w t)`` drives the orientation, its
magnitude drives the perimeter and the fluidity.  The protocol builds the flow and asks the
material for its periodic state (:meth:`~rheoframe.material.Material.periodic_state`:
Newton shooting on the half-period map, or plain integration until periodic, verified
either way; :mod:`rheoframe.solving.periodic`); the last period is analysed by
:func:`rheoframe.analysis.laos.analyse_oscillation`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from rheoframe.analysis.response import Response, Result
from rheoframe.flow import Flow
from rheoframe.solving.periodic import METHODS, PeriodicState
from rheoframe.validation import Choice, Integer, Real, RealArray

from .base import Protocol, check_material

__all__ = ["Oscillatory", "OscillatoryResult", "FrequencySweep", "AmplitudeSweep",
           "SweepResult"]


def _analysis_class():
    from rheoframe.analysis.laos import OscillationAnalysis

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
        agree to ``tol`` (after shooting, up to 12 more periods are integrated to polish it).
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
             "method": Choice(METHODS), "max_cycles": Integer(1)}

    @cached_property
    def flow(self) -> Flow:
        """The oscillatory shear flow ``gamma(t) = amplitude sin(frequency t)``."""
        return Flow.oscillatory_shear(self.amplitude, self.frequency)

    @property
    def period(self) -> float:
        """Period ``2 pi / frequency``, in time units."""
        return 2 * np.pi / self.frequency

    def _result(self, periodic: PeriodicState) -> OscillatoryResult:
        """Analyse the last period of ``periodic`` and record the protocol."""
        from rheoframe.analysis.laos import analyse_oscillation

        r, window = periodic.response, periodic.window
        analysis = analyse_oscillation(r.time[window], r.strain[window],
                                       r.shear_stress[window], frequency=self.frequency,
                                       amplitude=self.amplitude)
        response = self.finish(r, periodicity=periodic.periodicity, periods=periodic.periods)
        return OscillatoryResult(response, analysis, periodic.periodicity, periodic.periods,
                                 self.to_dict())

    def run(self, material, **options) -> OscillatoryResult:
        """Periodic response of ``material``; raises if it is not periodic to ``tol``.

        The material's :meth:`~rheoframe.material.Material.periodic_state` does the work;
        ``options`` go to ``material.respond`` (continuum models: ``solver`` defaults to a
        tight Rosenbrock, ``rtol = 1e-10``).  Materials that cannot restart from a given
        state (the vertex model) are run once for ``cycles`` periods (choose ``cycles`` and a
        ``tol`` that suits their noise).

        Raises
        ------
        SolverError
            Not periodic to ``tol``, or an integration failed; the message names this
            protocol, the material and the period.
        """
        check_material(self, material)
        with self.failures(material):
            periodic = material.periodic_state(
                self.flow, cycles=self.cycles, points_per_cycle=self.points_per_cycle,
                tol=self.tol, method=self.method, max_cycles=self.max_cycles, **options)
        return self._result(periodic)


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
