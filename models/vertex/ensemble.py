"""Several vertex runs at once, one process per core: the default way to use every core.

Parallel numba kernels cannot be loaded from numba's cache (numba issue #8578), so the
kernels are serial and cached by default; independent runs (seeds, ``p0`` values, rates) are
spread over processes instead.  Each worker runs exactly the serial code, so every result is
bit for bit the one a serial loop gives.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow

from .model import VertexModel

__all__ = ["respond_ensemble"]


def _respond(job: tuple) -> Response:
    model, flow, times, options = job
    return model.respond(flow, times, **options)


def respond_ensemble(
    models: Sequence[VertexModel],
    flow: Flow,
    times: np.ndarray,
    *,
    workers: int | None = None,
    **options,
) -> list[Response]:
    """``[model.respond(flow, times, **options) for model in models]``, in parallel.

    Parameters
    ----------
    models : sequence of VertexModel
        The runs (e.g. one per seed).
    flow : Flow
        Imposed flow, as for :meth:`VertexModel.respond`.
    times : ndarray, shape (n,)
        Output times.
    workers : int, optional
        Number of processes (>= 1; default: the number of cores available, at most
        ``len(models)``); 1 runs in this process.
    **options
        Passed to every ``respond`` (not ``checkpoint``: give each model its own run).

    Returns
    -------
    list of Response
        In the order of ``models``, identical to the serial results.
    """
    models = list(models)
    if not models or not all(isinstance(m, VertexModel) for m in models):
        raise TypeError("models must be a non-empty sequence of VertexModel")
    if "checkpoint" in options:
        raise ValueError("respond_ensemble takes no checkpoint: run checkpointed models alone")
    if workers is None:
        workers = min(len(models), len(os.sched_getaffinity(0)))
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    jobs = [(m, flow, np.asarray(times, dtype=float), options) for m in models]
    if workers == 1:
        return [_respond(job) for job in jobs]
    with ProcessPoolExecutor(max_workers=int(workers)) as pool:
        return list(pool.map(_respond, jobs))
