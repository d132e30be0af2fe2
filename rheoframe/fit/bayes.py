"""Posterior sampling of a fit with emcee, and its corner plot (extra ``bayes``).

The likelihood is Gaussian in the weighted residuals, ``log L = -chi2 / 2`` (divided by the
best fit's reduced chi-square when the data carry no errors), with uniform priors inside
the fit's bounds.  emcee and corner are imported only when these functions are called.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rheoframe.fit.problem import FitProblem
from rheoframe.fit.report import FitResult

__all__ = ["Posterior", "sample_posterior", "corner_plot", "MIN_STEPS"]

#: Fewest steps per walker a posterior run takes (``rheoframe fit --posterior`` too).
MIN_STEPS = 10


@dataclass
class Posterior:
    """Posterior samples.

    Attributes
    ----------
    names : list of str
    samples : ndarray, shape (m, k)
        Flattened chains after burn-in and thinning.
    log_prob : ndarray, shape (m,)
    acceptance : float
        Mean acceptance fraction.
    autocorr : ndarray, shape (k,)
        Integrated autocorrelation times (steps; nan where the chain is too short).
    """

    names: list[str]
    samples: np.ndarray
    log_prob: np.ndarray
    acceptance: float
    autocorr: np.ndarray

    def summary(self) -> dict[str, dict[str, float]]:
        """Per parameter: mean, std and the 16/50/84 % quantiles."""
        q = np.percentile(self.samples, [16, 50, 84], axis=0)
        return {n: {"mean": float(self.samples[:, i].mean()),
                    "std": float(self.samples[:, i].std(ddof=1)),
                    "q16": float(q[0, i]), "median": float(q[1, i]), "q84": float(q[2, i])}
                for i, n in enumerate(self.names)}

    def save(self, path: str | Path) -> Path:
        """Write the samples to ``.npz`` (no pickle)."""
        path = Path(path)
        with open(path, "wb") as fh:
            np.savez_compressed(fh, names=np.array(self.names), samples=self.samples,
                                log_prob=self.log_prob, acceptance=self.acceptance,
                                autocorr=self.autocorr)
        return path


def sample_posterior(problem: FitProblem, result: FitResult, *, walkers: int | None = None,
                     steps: int = 1000, burn: int | None = None, thin: int = 1,
                     seed: int = 0) -> Posterior:
    """Sample the posterior around a fit's optimum with emcee's ensemble sampler.

    Parameters
    ----------
    problem, result : the fit
    walkers : int, optional
        Number of walkers (default ``max(4 k, 16)``, even).
    steps : int
        Steps per walker (``>= MIN_STEPS``, 10).
    burn : int, optional
        Steps discarded (default ``steps // 4``).
    thin : int
        Keep every ``thin``-th step.
    seed : int
        Seeds the walkers' start and the sampler.
    """
    try:
        import emcee
    except ImportError:   # pragma: no cover - the extra is installed in CI
        raise ImportError("posterior sampling needs the 'bayes' extra: "
                          "pip install 'rheoframe[bayes]'") from None
    if int(steps) != steps or steps < MIN_STEPS:
        raise ValueError(f"steps = {steps!r} must be an integer >= {MIN_STEPS}")
    k = len(result.names)
    walkers = int(walkers or max(4 * k, 16))
    walkers += walkers % 2
    if walkers < 2 * k:
        raise ValueError(f"walkers = {walkers} must be >= 2 k = {2 * k}")
    burn = steps // 4 if burn is None else int(burn)
    if not 0 <= burn < steps:
        raise ValueError(f"burn = {burn!r} must satisfy 0 <= burn < steps")
    scale = 1.0 if result.weighted else max(result.reduced_chi2, np.finfo(float).tiny)
    lo, hi = problem.lower, problem.upper

    def log_prob(theta: np.ndarray) -> float:
        if np.any(theta < lo) or np.any(theta > hi):
            return -np.inf
        r = problem.residuals(theta)
        return -0.5 * float(r @ r) / scale

    rng = np.random.default_rng(seed)
    width = np.where(np.isfinite(result.errors), result.errors,
                     1e-3 * np.maximum(np.abs(result.values), 1e-3))
    start = result.values + 0.1 * width * rng.normal(size=(walkers, k))
    start = np.clip(start, lo, hi)
    sampler = emcee.EnsembleSampler(walkers, k, log_prob)
    sampler.random_state = np.random.RandomState(int(rng.integers(2**31))).get_state()
    sampler.run_mcmc(start, int(steps), progress=False)
    try:
        tau = sampler.get_autocorr_time(discard=burn, quiet=True)
    except Exception:   # emcee raises when the chain is far too short
        tau = np.full(k, np.nan)
    return Posterior(list(result.names), sampler.get_chain(discard=burn, thin=thin, flat=True),
                     sampler.get_log_prob(discard=burn, thin=thin, flat=True),
                     float(np.mean(sampler.acceptance_fraction)), np.asarray(tau, float))


def corner_plot(posterior: Posterior, path: str | Path, truths=None) -> Path:
    """Corner plot of the samples (``corner`` package) saved to ``path``."""
    try:
        import corner
    except ImportError:   # pragma: no cover
        raise ImportError("corner plots need the 'bayes' extra: "
                          "pip install 'rheoframe[bayes]'") from None
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = corner.corner(posterior.samples, labels=posterior.names, truths=truths,
                        quantiles=[0.16, 0.5, 0.84], show_titles=True, title_fmt=".4g")
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
