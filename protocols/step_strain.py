"""Stress relaxation after a step of shear strain: the relaxation modulus ``G(t, g0)``."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow, FlowHistory
from rheoframe.material import NotSupported
from rheoframe.validation import Choice, Integer, Real

from .base import Protocol, at_times, check_material, settings_from_data

__all__ = ["StepStrain", "relaxation_times", "check_relaxation_grid", "plain_state",
           "relaxation_for_data", "GRID_RULES"]

SPACINGS = ("log", "linear")

#: Checks of the settings of a relaxation output grid (:func:`relaxation_times`).
GRID_RULES = {"duration": Real(0.0), "n": Integer(2), "spacing": Choice(SPACINGS),
              "decades": Real(0.0)}

#: The smallest positive float: a log grid's first time must not round below it (to 0).
_SMALLEST = float(np.nextafter(0.0, 1.0))


def relaxation_times(duration: float, n: int, spacing: str = "log",
                     decades: float = 6.0) -> np.ndarray:
    """Output times of a relaxation, measured from its start.

    Parameters
    ----------
    duration : float
        Last output time ``> 0`` (time).
    n : int
        Number of outputs ``>= 2``.
    spacing : {"log", "linear"}
        ``"log"``: ``t = 0``, then ``n - 1`` times log-spaced from
        ``duration * 10**-decades`` to ``duration`` (relaxation spans decades);
        ``"linear"``: ``linspace(0, duration, n)``.
    decades : float
        Span of the log grid, ``> 0``.

    Returns
    -------
    ndarray, shape (n,)
    """
    if spacing == "linear":
        return np.linspace(0.0, duration, n)
    return np.concatenate([[0.0], np.geomspace(duration * 10.0**-decades, duration, n - 1)])


def check_relaxation_grid(duration: float, n: int, spacing: str = "log",
                          decades: float = 6.0) -> None:
    """``ValueError`` naming the settings unless :func:`relaxation_times` gives ``n``
    strictly increasing, finite times from 0 (the settings already passed
    :data:`GRID_RULES`).

    Refused: a log grid whose first time ``duration * 10**-decades`` underflows to 0 (e.g.
    ``decades = 400``, which numpy's ``geomspace`` would only refuse when the run starts),
    and a grid whose consecutive times coincide in floating point (a log grid with too few
    decades for its ``n``, a linear grid too short for its ``n``).

    Raises
    ------
    ValueError
        Naming ``decades`` (or ``duration`` and ``n``) and the allowed range.
    """
    if spacing == "log" and not duration * 10.0 ** -decades > 0:
        most = min(0.0, math.log10(duration)) - math.log10(_SMALLEST)  # 10**-decades too
        raise ValueError(f"decades = {decades!r} is too many for duration = {duration!r}: the "
                         f"first output time duration * 10**-decades underflows to 0 "
                         f"(0 < decades <= about {most:.4g} here)")
    times = relaxation_times(duration, n, spacing, decades)
    if np.all(np.diff(times) > 0):
        return
    if spacing == "log":
        raise ValueError(f"decades = {decades!r} is too few for n = {n} log-spaced outputs "
                         f"up to duration = {duration!r}: consecutive output times coincide "
                         f"(give more decades or a smaller n)")
    raise ValueError(f"duration = {duration!r} is too short for n = {n} linearly spaced "
                     f"outputs: consecutive output times coincide (give a longer duration or "
                     f"a smaller n)")


def relaxation_for_data(cls: type, settings: dict, x_name: str,
                        x: np.ndarray) -> tuple[Protocol, np.ndarray | None]:
    """:meth:`Protocol.for_data` of a relaxation or creep (outputs at ``times()``, from the
    step, the stress jump or the stop): the protocol at the data's own times, whatever
    their spacing (:func:`~rheoframe.protocols.base.at_times`; everything else, the step,
    the stress jump, the shear before the stop, is the protocol's own code).  Where the
    data start after ``t = 0``, ``t = 0`` is prepended and ``index`` drops it.

    Raises
    ------
    ValueError
        Where ``settings`` give ``duration``, ``n``, ``spacing`` or ``decades`` (the time
        column sets them), or a time is negative.
    """
    settings_from_data(settings, ("duration", "n", "spacing", "decades"), x_name)
    if x[0] < 0:
        raise ValueError(f"{cls.__name__} times are measured from the start of the "
                         f"relaxation or creep and must be >= 0; the first is {x[0]:g}")
    times, index = x, None
    if times[0] > 0:
        times = np.concatenate([[0.0], times])
        index = np.arange(1, times.size)
    protocol = cls(**settings, duration=float(times[-1]), n=int(times.size))
    return at_times(protocol, times), index


def plain_state(fields: dict) -> dict:
    """A state by field name as JSON-ready data (floats and nested lists)."""
    return {k: np.asarray(v, dtype=float).tolist() for k, v in fields.items()}


def last_state(response: Response) -> dict:
    """The state at the last output of ``response``, by field name."""
    return {name: values[-1] for name, values in response.fields.items()}


@dataclass(frozen=True)
class StepStrain(Protocol):
    """Stress relaxation after a step of shear strain ``amplitude`` applied from rest.

    The step is instantaneous by default: the exact ``rate -> inf`` limit of a ramp, from
    ``material.instantaneous_step`` (materials with ``capabilities.instantaneous_step``:
    continuum models, :func:`rheoframe.solving.step.instantaneous_step`).  With ``ramp_time`` it is
    a finite ramp at rate ``amplitude / ramp_time`` (any material).  The material then
    relaxes with no flow (``Flow.simple_shear(0.0)``).

    Parameters
    ----------
    amplitude : float
        Step strain ``g0 > 0`` (dimensionless).
    duration : float
        Length of the relaxation ``> 0`` (time).
    n : int
        Number of outputs ``>= 2`` (see :func:`relaxation_times`).
    ramp_time : float, optional
        Duration ``> 0`` of a finite ramp (time); ``None`` for the instantaneous step.
    spacing : {"log", "linear"}
        Output grid: ``t = 0`` then log-spaced over ``decades`` decades up to ``duration``
        (default), or uniform.
    decades : float
        Span of the log grid.

    Notes
    -----
    :meth:`run` returns the relaxation phase as a :class:`~rheoframe.analysis.response.Response`:
    ``time`` from the end of the step (ramp), ``strain`` the held ``g0``, the output column
    ``relaxation_modulus`` (``G(t, g0) = Sigma_xy(t) / g0``, stress units; also
    ``response.relaxation_modulus`` and :meth:`relaxation_modulus`), and in ``info``
    ``"step_state"`` (the state right after the step) and ``"protocol"``.

    Examples
    --------
    >>> import rheoframe as rf
    >>> step = rf.protocols.StepStrain(amplitude=0.1, duration=10.0, n=61)
    >>> r = step.run(rf.models.Maxwell())
    >>> round(float(r.relaxation_modulus[0]), 12)
    1.0
    """

    amplitude: float
    duration: float
    n: int = 201
    ramp_time: float | None = None
    spacing: str = "log"
    decades: float = 6.0

    rules = {"amplitude": Real(0.0), **GRID_RULES, "ramp_time": Real(0.0, optional=True)}
    axes = ("time",)
    relaxation = True
    for_data = classmethod(relaxation_for_data)

    def check(self) -> None:
        """The output grid must be strictly increasing (:func:`check_relaxation_grid`)."""
        check_relaxation_grid(self.duration, self.n, self.spacing, self.decades)

    def times(self) -> np.ndarray:
        """Output times of the relaxation, shape ``(n,)``, from the end of the step."""
        return relaxation_times(self.duration, self.n, self.spacing, self.decades)

    def relaxation_modulus(self, response: Response) -> np.ndarray:
        """``G(t, g0) = Sigma_xy(t) / g0`` of a response of :meth:`run`, shape ``(n,)``."""
        return response.shear_stress / self.amplitude

    def _run_history(self, material, **options) -> Response:
        """Ramp and relaxation as one piecewise flow, for materials that cannot restart
        from a state (simulations).
        """
        history = FlowHistory((Flow.simple_shear(self.amplitude / self.ramp_time),
                               Flow.simple_shear(0.0)), (self.ramp_time, np.inf))
        times = self.ramp_time + self.times()
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"{self.describe()}: on {type(material).__name__} the relaxation "
                             f"is timed from the start of the ramp, and its first output times "
                             f"are lost in ramp_time = {self.ramp_time!r}: give fewer decades "
                             f"or a shorter ramp")
        with self.failures(material):
            response = material.respond(history, np.concatenate([[0.0], times]), **options)
        cut = slice(1, None)
        response = dataclasses.replace(
            response, stress=response.stress[cut], time=response.time[cut] - self.ramp_time,
            strain=np.full(times.size, self.amplitude),
            fields={k: v[cut] for k, v in response.fields.items()})
        return self.finish(response,
                           outputs={"relaxation_modulus": self.relaxation_modulus(response)})

    def run(self, material, **options) -> Response:
        """Step, then relax; ``options`` go to ``material.respond`` (e.g. ``solver``).

        Raises
        ------
        TypeError
            Instantaneous step on a material that declares none (give ``ramp_time``).
        SolverError
            An integration failed; the message names the protocol and its parameters, the
            phase, the flow of the failing phase (rate 0: the relaxation) and the clock
            reached.
        """
        check_material(self, material)
        caps = material.capabilities
        if self.ramp_time is None and not caps.instantaneous_step:
            raise NotSupported(f"{self.describe()}: {type(material).__name__} has no "
                               f"instantaneous step; impose the step as a finite ramp "
                               f"(ramp_time=...)")
        if not caps.restart:
            return self._run_history(material, **options)
        if self.ramp_time is None:
            with self.failures(material, "instantaneous step"):
                state = material.instantaneous_step(self.amplitude)
        else:
            with self.failures(material, "ramp"):
                ramp = material.respond(Flow.simple_shear(self.amplitude / self.ramp_time),
                                        np.array([0.0, self.ramp_time]), **options)
            state = last_state(ramp)
        with self.failures(material, "relaxation"):
            response = material.respond(Flow.simple_shear(0.0), self.times(), initial=state,
                                        **options)
        response = dataclasses.replace(response,
                                       strain=np.full(response.time.size, self.amplitude))
        return self.finish(response,
                           outputs={"relaxation_modulus": self.relaxation_modulus(response)},
                           step_state=plain_state(state))
