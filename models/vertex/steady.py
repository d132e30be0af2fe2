"""The steady window of a startup run and standard errors of its averages.

The start of the steady state is found by automated equilibration detection (Chodera,
J. Chem. Theory Comput. 12, 1799 (2016); ``pymbar.timeseries.detect_equilibration``): the
discarded prefix ``t0`` maximises the number of effectively uncorrelated samples
``N_eff = (N - t0) / g(t0)`` left, ``g`` the statistical inefficiency ``1 + 2 tau_int``.  This
removes the loading ramp and the stress overshoot without a hand-set threshold.  The standard
error of a window average is ``std / sqrt(N_eff)`` with ``g`` from the integrated
autocorrelation time of that quantity over the window (``statistical_inefficiency``).
"""

from __future__ import annotations

import contextlib
import io
import warnings

import numpy as np

__all__ = ["steady_window", "window_mean"]


def _timeseries():
    """``pymbar.timeseries``, imported without the banner pymbar prints when JAX is missing."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from pymbar import timeseries
    return timeseries


def steady_window(series: np.ndarray, min_fraction: float = 0.25) -> int:
    """Index at which the steady window of ``series`` starts.

    Parameters
    ----------
    series : ndarray, shape (n,)
        Equally spaced samples (e.g. the shear stress at equal strain steps), n >= 4.
    min_fraction : float
        The window keeps at least this fraction of the samples (0 < min_fraction <= 1).

    Returns
    -------
    int
        ``t0``: samples ``series[t0:]`` form the steady window.
    """
    timeseries = _timeseries()
    x = np.asarray(series, dtype=float)
    if x.ndim != 1 or x.size < 4 or not np.all(np.isfinite(x)):
        raise ValueError("series must be a finite 1-D array of at least 4 samples")
    if not 0 < min_fraction <= 1:
        raise ValueError(f"min_fraction must be in (0, 1], got {min_fraction!r}")
    if np.ptp(x) == 0:
        return 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0, _, _ = timeseries.detect_equilibration(x, fast=False)
    return int(min(t0, x.size - max(2, int(np.ceil(min_fraction * x.size)))))


def window_mean(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over the first axis and its standard error from the statistical inefficiency.

    Parameters
    ----------
    samples : ndarray, shape (n, ...)
        Correlated, equally spaced samples of a scalar or tensor (each component treated on
        its own).

    Returns
    -------
    mean, error : ndarray, shape (...)
        ``error = std / sqrt(n / g)``, ``g = 1 + 2 tau_int >= 1``; zero for a constant
        component.
    """
    timeseries = _timeseries()
    x = np.asarray(samples, dtype=float)
    flat = x.reshape(x.shape[0], -1)
    err = np.zeros(flat.shape[1])
    for j in range(flat.shape[1]):
        col = flat[:, j]
        if np.ptp(col) == 0:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            g = max(1.0, float(timeseries.statistical_inefficiency(col, fast=False)))
        err[j] = col.std(ddof=1) / np.sqrt(col.size / g)
    return x.mean(axis=0), err.reshape(x.shape[1:])
