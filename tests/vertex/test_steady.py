"""The steady window and its standard errors, on synthetic series with known answers."""

import numpy as np
import pytest

from rheoframe.models.vertex.steady import steady_window, window_mean


def ar1(rng, n, phi, sigma=1.0):
    """AR(1) noise x_k = phi x_{k-1} + e_k, stationary from the start; var = sigma^2."""
    e = rng.normal(scale=sigma * np.sqrt(1 - phi**2), size=n)
    x = np.empty(n)
    x[0] = rng.normal(scale=sigma)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + e[k]
    return x


def startup_like(rng, n=400, phi=0.7, noise=0.02, level=0.3):
    """A ramp to an overshoot at 15 % of the run, decaying onto a plateau, plus AR(1) noise."""
    s = np.linspace(0.0, 1.0, n)
    ramp = np.minimum(s / 0.15, 1.0) * (level + 0.15)
    overshoot = np.where(s > 0.15, level + 0.15 * np.exp(-(s - 0.15) / 0.05), ramp)
    return overshoot + ar1(rng, n, phi, noise)


def test_the_ramp_and_overshoot_are_discarded():
    rng = np.random.default_rng(0)
    starts = []
    for _ in range(10):
        x = startup_like(rng)
        t0 = steady_window(x)
        starts.append(t0)
        mean, err = window_mean(x[t0:])
        assert abs(mean - 0.3) < 4 * err + 1e-3  # no bias left from the transient
    # the deterministic transient is below the noise (0.02) from s = 0.15 + 0.05 ln(7.5) = 0.25
    assert min(starts) >= 0.15 * 400 and np.median(starts) >= 0.2 * 400
    assert max(starts) <= 0.75 * 400


def test_a_stationary_series_keeps_most_of_its_samples():
    rng = np.random.default_rng(1)
    starts = [steady_window(ar1(rng, 500, 0.5)) for _ in range(20)]
    assert np.median(starts) < 50


@pytest.mark.parametrize("phi", [0.0, 0.8])
def test_standard_error_matches_the_spread_of_means(phi):
    """For AR(1), var(mean) = sigma^2 / n (1 + phi) / (1 - phi): the estimate and the
    replicate spread both agree with it."""
    rng = np.random.default_rng(2)
    n, reps = 800, 120
    means, errs = [], []
    for _ in range(reps):
        m, e = window_mean(ar1(rng, n, phi))
        means.append(m)
        errs.append(e)
    exact = np.sqrt((1 + phi) / (1 - phi) / n)
    assert np.std(means) == pytest.approx(exact, rel=0.2)  # 120 replicates: ~7 % scatter
    assert np.mean(errs) == pytest.approx(exact, rel=0.2)


def test_tensor_samples_and_constant_components():
    rng = np.random.default_rng(3)
    x = np.zeros((300, 2, 2))
    x[:, 0, 1] = x[:, 1, 0] = ar1(rng, 300, 0.5)
    mean, err = window_mean(x)
    assert mean.shape == err.shape == (2, 2)
    assert err[0, 0] == 0 and err[0, 1] == err[1, 0] > 0


def test_bad_series():
    with pytest.raises(ValueError, match="series"):
        steady_window(np.array([1.0, np.nan, 2.0, 3.0]))
    with pytest.raises(ValueError, match="min_fraction"):
        steady_window(np.arange(10.0), min_fraction=0)
    assert steady_window(np.ones(10)) == 0
