"""Drive a shear run through its output times: observables, progress bar, checkpoints.

Observables are computed only at the output times.  The compiled integrator runs in chunks of
``chunk_steps`` steps (chunking never changes the trajectory), between which the progress bar
is updated, periodic checkpoints are written and Ctrl-C is honoured: SIGINT is deferred to the
next chunk boundary, where a consistent checkpoint is written before ``KeyboardInterrupt`` is
re-raised.  Resuming from a checkpoint reproduces the uninterrupted run bit for bit.
The progress bar redraws at most every :data:`PROGRESS_SECONDS` wall seconds.

With a checkpoint file the first checkpoint is written as soon as the run starts (the rest
state exists), then every ``checkpoint_interval`` wall seconds and at the end.  A run whose
state turns NaN or inf stops with :class:`~rheoframe.models.vertex.dynamics.NonFiniteStateError`
naming the time and strain; the last (finite) checkpoint is kept.  Every error that stops
the run part-way (a :class:`~rheoframe.models.vertex.dynamics.VertexRunError`) leaves with the
outputs recorded so far (``partial_outputs``, which ``VertexModel.respond`` turns into the
error's ``partial`` response).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time as _clock
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from .checkpoint import save_checkpoint
from .dynamics import (
    NonFiniteStateError,
    VertexRunError,
    advance,
    check_box,
)
from .observables import measure
from .system import System

__all__ = ["run_shear", "check_resume", "PROGRESS_SECONDS"]

#: Least wall time between two redraws of the progress bar (tqdm's ``mininterval``).
PROGRESS_SECONDS = 0.5


@contextlib.contextmanager
def _deferred_sigint():
    """Turn SIGINT into a flag while the block runs (main thread only)."""
    flag = {"hit": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame):
        flag["hit"] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


#: Header keys that may differ between a checkpoint and the run resuming it.
_VOLATILE = ("times", "format", "counters", "rest_state", "dt_next", "rho")


def _record(system: System, time: float, t1_count: int, steps: int, orientation: str) -> dict:
    check_box(system.tissue, time)
    obs = measure(system, orientation)
    bad = [k for k, v in obs.items() if not np.all(np.isfinite(v))]
    if bad or not np.isfinite(system.tissue.strain):
        raise NonFiniteStateError(
            f"non-finite {', '.join(bad) or 'strain'} at t = {time:.6g} "
            f"(strain {system.tissue.strain:.6g})"
        )
    return dict(time=time, strain=system.tissue.strain, t1_count=t1_count, steps=steps, **obs)


def _stack(rows: list[dict]) -> dict[str, np.ndarray]:
    """Recorded outputs as arrays, the output index first (empty if there are none)."""
    return {k: np.array([r[k] for r in rows]) for k in rows[0]} if rows else {}


_ABSENT = object()


def _differences(old: dict, new: dict, prefix: str = "") -> list[tuple[str, str]]:
    """``(setting, "<old> in the checkpoint, <new> here")`` for every entry that differs;
    the model's parameters are named bare (``p0``), the flow's as ``flow.rate``.
    """
    out = []
    for key in dict.fromkeys([*new, *old]):
        a, b = old.get(key, _ABSENT), new.get(key, _ABSENT)
        name = "" if key == "parameters" and not prefix else f"{prefix}{key}."
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, name)
        elif a != b:
            shown = ["(none)" if v is _ABSENT else repr(v) for v in (a, b)]
            out.append((name[:-1], f"{shown[0]} in the checkpoint, {shown[1]} here"))
    return out


def _times_difference(saved: list, times: list) -> str | None:
    """Why the checkpoint's output times are not a prefix of ``times``, or None."""
    if len(saved) > len(times):
        return (f"the checkpoint holds {len(saved)} output times, this run only "
                f"{len(times)}")
    for i, (a, b) in enumerate(zip(saved, times, strict=False)):
        if a != b:
            return f"output time {i} is {a!r} in the checkpoint, {b!r} here"
    return None


class ResumeMismatch(ValueError):
    """A checkpoint belongs to a different run; ``differences`` names what differs.

    Attributes
    ----------
    differences : list of str
        The settings that differ: model parameters by name (``"p0"``, ``"n_cells"``), flow
        settings as ``"flow.<name>"``, ``"model"`` and ``"times"`` (the output times).
    """

    def __init__(self, message: str, differences: list[str]) -> None:
        super().__init__(message)
        self.differences = differences


def check_resume(header: dict, checkpoint: str | Path, saved: dict) -> None:
    """Raise :class:`ResumeMismatch` (a ``ValueError``) unless checkpoint header ``saved``
    belongs to the run ``header``, naming every setting that differs.

    The runs must agree on everything but the output times, of which the checkpoint may
    hold a prefix.
    """
    new = {k: v for k, v in header.items() if k not in _VOLATILE}
    old = {k: v for k, v in saved.items() if k not in _VOLATILE}
    found = _differences(old, new)
    times = _times_difference(list(saved["times"]), list(header["times"]))
    if times is not None:
        found.append(("times", times))
    if found:
        what = "; ".join(f"{name}: {text}" for name, text in found)
        raise ResumeMismatch(f"{checkpoint} belongs to a different run ({what})",
                             [name for name, _ in found])


def run_shear(
    system: System,
    rate: float,
    times: np.ndarray,
    header: dict,
    *,
    frequency: float = 0.0,
    schedule: tuple = (),
    progress: bool = False,
    checkpoint: str | Path | None = None,
    checkpoint_interval: float = 60.0,
    resumed: tuple | None = None,
    callback: Callable[[int, dict], None] | None = None,
    orientation: str = "paper",
    chunk_steps: int = 2000,
) -> tuple[dict[str, np.ndarray], dict]:
    """Shear ``system`` at ``rate`` from ``t = 0`` and record observables at ``times``.

    Parameters
    ----------
    system : System
        Starting configuration: the rest state at ``t = 0``, or the checkpoint's configuration
        when ``resumed`` is given (updated in place).
    rate : float
        Shear rate ``gd`` (1/time), or its amplitude when ``frequency > 0``.
    times : ndarray, shape (n,)
        Increasing output times ``>= 0``.
    header : dict
        JSON-serialisable run description stored in checkpoints.
    frequency : float
        Angular frequency of a harmonic rate ``rate cos(frequency t)``; 0 for constant.
    schedule : tuple of (end time, rate)
        Piecewise-constant rate history (overrides ``rate``): each rate holds until its end
        time, the last one thereafter.
    progress : bool
        Show a ``tqdm`` bar (time reached, strain, steps/s).
    checkpoint : path, optional
        Checkpoint file, written at the start, every ``checkpoint_interval`` wall seconds, at
        the end and on Ctrl-C.
    checkpoint_interval : float
        Wall seconds between checkpoints (>= 0).
    resumed : (tissue, time, records, header), optional
        A loaded checkpoint of this run (see :func:`check_resume`) to continue from.
    callback : callable, optional
        Called as ``callback(index, record)`` after each output.
    orientation : str
        Normalisation of the ``orientation`` output (see
        :data:`~rheoframe.models.vertex.observables.ORIENTATIONS`).
    chunk_steps : int
        Integrator steps between returns to Python.

    Returns
    -------
    records : dict of str to ndarray
        One entry per output time: ``time``, ``strain``, ``stress``, ``orientation``,
        ``orientation_<name>`` for every normalisation, ``perimeter``, ``energy``,
        ``t1_count``, ``steps`` and ``paper_stress``.
    info : dict
        ``steps``, ``t1_count``, ``t1_refused`` (T1s undone by the energy check in this
        process), ``rejected_steps`` (adaptive steps redone, in this process),
        ``force_evaluations`` (in this process, the spectral-radius estimates included),
        ``spectral_estimates`` and ``spectral_evaluations`` (the ``rkc`` and ``multirate``
        power iterations and their force evaluations, in this process), ``wall_time`` (s)
        and ``resumed_from`` (output index or None).

    Raises
    ------
    NonFiniteStateError
        If the state becomes NaN or inf (the message names the time and strain).
    VertexRunError
        Any error that stops the run part-way (those above, ``CellInversionError``,
        ``BoxTooSmallError``, ``StepStallError``); its ``partial_outputs`` attribute holds
        ``(records, info)`` as returned, over the outputs recorded before the failure
        (``records`` empty if there were none).
    """
    times = np.asarray(times, dtype=float)
    header = dict(header, times=times.tolist())
    rows: list[dict] = []
    time, t1_count, steps, resumed_from = 0.0, 0, 0, None
    if resumed is not None:
        _, time, saved, old = resumed
        t1_count, steps, n_rows = old["counters"]
        system.dt_next = float(old.get("dt_next", system.dt_next))
        system.rho, system.rho_age = old.get("rho", (system.rho, system.rho_age))
        rows = [{k: saved[k][i] for k in saved} for i in range(n_rows)]
        resumed_from = n_rows
    start = _clock.perf_counter()
    last_save = start

    def save() -> None:
        if not np.all(np.isfinite(system.tissue.positions)):
            raise NonFiniteStateError(
                f"non-finite vertex positions at t = {time:.6g} "
                f"(strain {system.tissue.strain:.6g}); the last checkpoint {checkpoint} is kept"
            )
        records = _stack(rows)
        meta = dict(header, counters=[int(t1_count), int(steps), len(rows)])
        meta["dt_next"] = float(system.dt_next)
        meta["rho"] = [float(system.rho), int(system.rho_age)]
        save_checkpoint(checkpoint, system.tissue, time, records, meta)

    if checkpoint is not None and resumed is None:
        save()

    def stop_if(hit: bool) -> None:
        if hit:
            if checkpoint is not None:
                save()
            raise KeyboardInterrupt(f"interrupted at t = {time:.6g}; checkpoint: {checkpoint}")

    def summary() -> dict:
        return {
            "steps": int(steps),
            "t1_count": int(t1_count),
            "t1_refused": int(system.work.counters[0]),
            "rejected_steps": int(system.work.counters[1]),
            "force_evaluations": int(system.work.counters[2]),
            "spectral_estimates": int(system.work.counters[3]),
            "spectral_evaluations": int(system.work.counters[5]),
            "wall_time": _clock.perf_counter() - start,
            "resumed_from": resumed_from,
        }

    bar = tqdm(
        total=float(times[-1]),
        disable=not progress,
        desc="vertex shear",
        mininterval=PROGRESS_SECONDS,
        bar_format="{l_bar}{bar}| t = {n:.4g}/{total:.4g} [{elapsed}<{remaining}{postfix}]",
    )
    bar.update(time)
    try:
        with _deferred_sigint() as interrupt, bar:
            for index in range(len(rows), len(times)):
                while time < times[index]:
                    t0, s0 = time, steps
                    wall0 = _clock.perf_counter()
                    target, now_rate = times[index], rate
                    for end, segment_rate in schedule:  # the segment in force at ``time``
                        now_rate = segment_rate
                        if time < end:
                            target = min(target, end)
                            break
                    try:
                        time, done, n_t1 = advance(
                            system, time, target, now_rate, chunk_steps, frequency
                        )
                    except VertexRunError as exc:
                        kept = f"; the last checkpoint {checkpoint} is kept" if checkpoint else ""
                        raise type(exc)(f"{exc}{kept}") from None
                    steps += done
                    t1_count += n_t1
                    rate_steps = (steps - s0) / max(_clock.perf_counter() - wall0, 1e-9)
                    bar.update(time - t0)
                    bar.set_postfix(strain=f"{system.tissue.strain:.4g}",  # drawn by update,
                                    steps_s=f"{rate_steps:.0f}", refresh=False)  # when due
                    now = _clock.perf_counter()
                    if checkpoint is not None and now - last_save > checkpoint_interval:
                        save()
                        last_save = now
                    stop_if(interrupt["hit"])
                rows.append(_record(system, time, t1_count, steps, orientation))
                if callback is not None:
                    callback(index, rows[-1])
                stop_if(interrupt["hit"])
            if checkpoint is not None:
                save()
    except VertexRunError as exc:
        exc.partial_outputs = (_stack(rows), summary())  # type: ignore[attr-defined]
        raise
    return _stack(rows), summary()
