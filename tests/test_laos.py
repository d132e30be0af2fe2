"""Tests of rheoframe.analysis.laos: synthetic oscillations with known harmonics.

Unless stated otherwise, "to 1e-10" means relative to the first-harmonic modulus
``|G'_1 + i G''_1|`` (or the corresponding viscosity ``/ w``).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import chebyshev

from rheoframe.analysis.laos import OscillationAnalysis, analyse_oscillation

TOL = 1e-10


def chebyshev_stress(t, g0, w, e, v, phase=0.0):
    """``g0 sum e_n T_n(x) + g0 w sum v_n T_n(y)``, built directly from Chebyshev series.

    ``e`` and ``v`` map odd order to coefficient; works for complex ``t`` (complex step).
    """
    theta = w * t + phase
    ce = np.zeros(max(e) + 1)
    cv = np.zeros(max(v) + 1)
    for n, c in e.items():
        ce[n] = c
    for n, c in v.items():
        cv[n] = c
    return g0 * chebyshev.chebval(np.sin(theta), ce) + g0 * w * chebyshev.chebval(np.cos(theta), cv)


def coherent_time(w, cycles, points, t0=0.0):
    """Uniform samples over exactly ``cycles`` periods, both end points included."""
    return t0 + np.linspace(0.0, cycles * 2 * np.pi / w, cycles * points + 1)


def padded(coefficients, size):
    out = np.zeros(size)
    out[: len(coefficients)] = coefficients
    return out


# --- linear viscoelasticity -------------------------------------------------------------------


@pytest.mark.parametrize("frequency_given", [True, False])
def test_linear_viscoelastic_signal(frequency_given):
    g0, w, storage, loss = 0.01, 3.0, 120.0, 45.0
    t = coherent_time(w, cycles=3, points=128, t0=0.25)
    strain = g0 * np.sin(w * t)
    stress = g0 * (storage * np.sin(w * t) + loss * np.cos(w * t))
    r = analyse_oscillation(t, strain, stress, frequency=w if frequency_given else None)

    assert isinstance(r, OscillationAnalysis)
    assert (r.cycles, r.points_per_cycle, r.n_points) == (3, 128, 384)
    assert r.frequency == pytest.approx(w, rel=1e-14)
    assert r.amplitude == pytest.approx(g0, rel=1e-13)
    scale = np.hypot(storage, loss)
    assert abs(r.storage_modulus - storage) < TOL * scale
    assert abs(r.loss_modulus - loss) < TOL * scale
    assert np.all(np.abs(r.odd_intensity_ratios) < 1e-12)
    assert r.odd_intensity_ratios.shape == (7,)
    assert r.even_harmonic_ratio < 1e-12
    assert r.residual < 1e-12
    for modulus in (r.minimum_strain_modulus, r.large_strain_modulus):
        assert abs(modulus - storage) < TOL * scale
    for viscosity in (r.minimum_rate_viscosity, r.large_rate_viscosity):
        assert abs(viscosity - loss / w) < TOL * scale / w
    assert abs(r.stiffening_ratio) < 1e-12
    assert abs(r.thickening_ratio) < 1e-12
    assert r.rate_amplitude == pytest.approx(g0 * w)


def test_shapes_and_orders():
    w = 1.0
    t = coherent_time(w, 2, 64)
    r = analyse_oscillation(t, np.sin(t), 2 * np.sin(t), n_harmonics=8)
    assert r.harmonics.tolist() == list(range(1, 9))
    assert r.chebyshev_orders.tolist() == [1, 3, 5, 7]
    for name in ("storage_harmonics", "loss_harmonics", "intensity_ratios"):
        assert getattr(r, name).shape == (8,)
    for name in ("elastic_coefficients", "viscous_coefficients"):
        assert getattr(r, name).shape == (4,)
    assert r.window[1] == pytest.approx(t[-1])
    assert r.window[1] - r.window[0] == pytest.approx(2 * 2 * np.pi / w)
    assert np.isnan(analyse_oscillation(t, np.sin(t), np.cos(t)).stiffening_ratio)
    assert np.isnan(analyse_oscillation(t, np.sin(t), np.sin(t)).thickening_ratio)


# --- nonlinear: known Chebyshev coefficients --------------------------------------------------

E = {1: 3.0, 3: 0.4, 5: -0.05}
V = {1: 1.2, 3: -0.1}


@pytest.mark.parametrize("frequency_given", [True, False])
def test_chebyshev_coefficients_recovered(frequency_given):
    g0, w, phase = 0.8, 2.3, 0.7
    t = coherent_time(w, cycles=4, points=256, t0=-1.3)
    strain = 0.05 + g0 * np.sin(w * t + phase)  # offset and phase are both allowed
    stress = chebyshev_stress(t, g0, w, E, V, phase)
    r = analyse_oscillation(t, strain, stress, frequency=w if frequency_given else None)

    scale = np.hypot(E[1], w * V[1])
    e_true = padded([E[1], E[3], E[5]], 8)
    v_true = padded([V[1], V[3]], 8)
    assert np.max(np.abs(r.elastic_coefficients - e_true)) < TOL * scale
    assert np.max(np.abs(r.viscous_coefficients - v_true)) < TOL * scale / w
    # Fourier view of the same coefficients: G'_n = e_n (-1)^((n-1)/2), G''_n = w v_n.
    assert np.max(np.abs(r.storage_harmonics[[0, 2, 4]] - [3.0, -0.4, -0.05])) < TOL * scale
    assert np.max(np.abs(r.loss_harmonics[[0, 2]] - [w * 1.2, w * -0.1])) < TOL * scale
    assert np.max(np.abs(r.storage_harmonics[1::2])) < TOL * scale
    i3 = np.hypot(0.4, w * 0.1) / np.hypot(3.0, w * 1.2)
    assert abs(r.odd_intensity_ratios[0] - i3) < TOL
    assert r.even_harmonic_ratio < TOL
    # Closed forms (Ewoldt 2008 eqs. 14-15).
    assert abs(r.minimum_strain_modulus - (3.0 - 3 * 0.4 + 5 * -0.05)) < TOL * scale
    assert abs(r.large_strain_modulus - (3.0 + 0.4 - 0.05)) < TOL * scale
    assert abs(r.minimum_rate_viscosity - (1.2 - 3 * -0.1)) < TOL * scale / w
    assert abs(r.large_rate_viscosity - (1.2 - 0.1)) < TOL * scale / w


def test_lissajous_moduli_against_tangents_and_secants_of_the_curve():
    """Independent route: tangents (complex-step derivatives) and secants of the synthetic
    Lissajous curve itself, on both branches, against the series formulas."""
    g0, w, phase = 1.5, 0.9, 0.3
    t = coherent_time(w, cycles=2, points=200)
    r = analyse_oscillation(t, g0 * np.sin(w * t + phase), chebyshev_stress(t, g0, w, E, V, phase))

    def stress(tt):
        return chebyshev_stress(tt, g0, w, E, V, phase)

    def stress_rate(tt, h=1e-30):
        return np.imag(stress(tt + 1j * h)) / h

    scale = np.hypot(E[1], w * V[1])
    for branch in (0.0, np.pi):
        t_zero_strain = (branch - phase) / w  # gamma = 0, gd = +-gd0
        t_max_strain = (branch + np.pi / 2 - phase) / w  # gamma = +-g0, gd = 0
        strain_rate = g0 * w * np.cos(w * t_zero_strain + phase)
        tangent = stress_rate(t_zero_strain) / strain_rate
        secant = stress(t_max_strain) / (g0 * np.sin(w * t_max_strain + phase))
        rate_accel = -g0 * w**2 * np.sin(w * t_max_strain + phase)
        viscous_tangent = stress_rate(t_max_strain) / rate_accel
        viscous_secant = stress(t_zero_strain) / strain_rate
        assert abs(r.minimum_strain_modulus - tangent) < TOL * scale
        assert abs(r.large_strain_modulus - secant) < TOL * scale
        assert abs(r.minimum_rate_viscosity - viscous_tangent) < TOL * scale / w
        assert abs(r.large_rate_viscosity - viscous_secant) < TOL * scale / w


def test_stiffening_and_thickening_ratios_signs():
    g0, w = 1.0, 1.0
    t = coherent_time(w, 2, 128)
    e1, e3, v1, v3 = 2.0, 0.3, 1.0, -0.2
    r = analyse_oscillation(
        t, np.sin(t), chebyshev_stress(t, g0, w, {1: e1, 3: e3}, {1: v1, 3: v3})
    )
    # e3 > 0: stiffening, S = 4 e3 / (e1 + e3) > 0; v3 < 0: thinning, T = 4 v3 / (v1 + v3) < 0.
    assert r.stiffening_ratio == pytest.approx(4 * e3 / (e1 + e3), abs=TOL)
    assert r.thickening_ratio == pytest.approx(4 * v3 / (v1 + v3), abs=TOL)
    assert r.stiffening_ratio > 0 > r.thickening_ratio


def test_even_harmonics_reported_but_not_in_chebyshev():
    g0, w = 0.5, 4.0
    t = coherent_time(w, 3, 96)
    storage = {1: 10.0, 2: 0.7, 3: -1.0}
    loss = {1: 4.0, 2: -0.2, 3: 0.5}
    stress = g0 * sum(storage[n] * np.sin(n * w * t) + loss[n] * np.cos(n * w * t) for n in storage)
    r = analyse_oscillation(t, g0 * np.sin(w * t), stress, n_harmonics=5)
    assert np.max(np.abs(r.storage_harmonics - padded([10.0, 0.7, -1.0], 5))) < TOL * 11
    assert np.max(np.abs(r.loss_harmonics - padded([4.0, -0.2, 0.5], 5))) < TOL * 11
    assert r.even_harmonic_ratio == pytest.approx(np.hypot(0.7, 0.2) / np.hypot(10, 4), abs=TOL)
    assert np.max(np.abs(r.elastic_coefficients - [10.0, 1.0, 0.0])) < TOL * 11
    assert np.max(np.abs(r.viscous_coefficients - [1.0, 0.125, 0.0])) < TOL * 11


# --- realistic records ------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_non_coherent_jittered_sampling(seed):
    """3.7 periods, ~200 samples per period with +-30 % random jitter, frequency estimated.

    Documented accuracy of the quintic-spline resampling at 200 points per period with
    harmonics up to the fifth: < 1e-9 relative to the fundamental (measured ~6e-11).
    """
    rng = np.random.default_rng(seed)
    g0, w, phase = 0.6, 5.0, 1.1
    n = int(3.7 * 200)
    dt = 3.7 * 2 * np.pi / w / n
    t = 2.0 + dt * (np.arange(n) + rng.uniform(-0.3, 0.3, n))
    r = analyse_oscillation(t, g0 * np.sin(w * t + phase), chebyshev_stress(t, g0, w, E, V, phase))
    assert r.cycles == 3
    assert abs(r.frequency - w) < 1e-12 * w
    scale = np.hypot(E[1], w * V[1])
    assert np.max(np.abs(r.elastic_coefficients - padded([3.0, 0.4, -0.05], 8))) < 1e-9 * scale
    assert np.max(np.abs(r.viscous_coefficients - padded([1.2, -0.1], 8))) < 1e-9 * scale / w
    assert r.residual < 1e-8


def test_transient_at_start_is_excluded():
    """Only the last whole periods are analysed: a start-up transient that has died out by
    then does not bias the result."""
    w = 2.0
    t = np.linspace(0.0, 5.5 * 2 * np.pi / w, 5 * 160 + 81)
    stress = 7.0 * np.sin(w * t) + 3.0 * np.cos(w * t) + 50.0 * np.exp(-40.0 * t)
    r = analyse_oscillation(t, np.sin(w * t), stress, frequency=w)
    assert r.cycles == 5
    assert r.window[0] == pytest.approx(0.5 * 2 * np.pi / w)
    assert abs(r.storage_modulus - 7.0) < TOL * 7.6
    assert abs(r.loss_modulus - 3.0) < TOL * 7.6


def test_noisy_measurement():
    rng = np.random.default_rng(3)
    g0, w = 0.02, 6.0
    n = 3000
    t = (np.arange(n) + rng.uniform(-0.3, 0.3, n)) * (4.3 * 2 * np.pi / w / n)
    strain = g0 * np.sin(w * t) * (1 + 1e-3 * rng.standard_normal(t.size))
    stress = g0 * (50.0 * np.sin(w * t) + 20.0 * np.cos(w * t)) + 1e-3 * rng.standard_normal(t.size)
    r = analyse_oscillation(t, strain, stress)
    assert r.frequency == pytest.approx(w, rel=1e-4)
    # Expected noise-limited error ~ 1e-3 sqrt(2 / n) / g0 ~ 1e-3 Pa.
    assert r.storage_modulus == pytest.approx(50.0, abs=1e-2)
    assert r.loss_modulus == pytest.approx(20.0, abs=1e-2)
    assert 1e-4 < r.residual < 1e-2


def test_amplitude_argument_normalises():
    w = 1.0
    t = coherent_time(w, 2, 64)
    r = analyse_oscillation(t, 0.1 * np.sin(t), 0.1 * 8.0 * np.sin(t), amplitude=0.2)
    assert r.amplitude == 0.2
    assert r.storage_modulus == pytest.approx(4.0, rel=1e-12)


def test_residual_flags_non_periodic_response():
    w = 1.0
    t = coherent_time(w, 4, 64)
    # A component at w/4 is not a harmonic of w: rms 0.1 against rms 1 of the fundamental.
    stress = np.sqrt(2) * np.sin(t) + 0.1 * np.sqrt(2) * np.sin(0.25 * t)
    r = analyse_oscillation(t, np.sin(t), stress)
    assert r.residual == pytest.approx(0.1 / np.hypot(1, 0.1), rel=1e-10)


# --- property tests ---------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    g0=st.floats(1e-4, 10.0),
    log_w=st.floats(-2.0, 2.0),
    phase=st.floats(0.0, 2 * np.pi),
    start=st.floats(-10.0, 10.0),
    cycles=st.integers(1, 5),
    points=st.integers(48, 300),
    e1=st.floats(0.1, 10.0),
    e3=st.floats(-0.2, 0.2),
    e5=st.floats(-0.05, 0.05),
    v1=st.floats(0.0, 10.0),
    v3=st.floats(-0.2, 0.2),
    frequency_given=st.booleans(),
)
def test_property_recovery(
    g0, log_w, phase, start, cycles, points, e1, e3, e5, v1, v3, frequency_given
):
    w = 10.0**log_w
    t = coherent_time(w, cycles, points, t0=start * 2 * np.pi / w)
    e = {1: e1, 3: e3 * e1, 5: e5 * e1}
    v = {1: v1, 3: v3 * v1}
    stress = chebyshev_stress(t, g0, w, e, v, phase)
    r = analyse_oscillation(
        t, g0 * np.sin(w * t + phase), stress, frequency=w if frequency_given else None
    )
    scale = np.hypot(e1, w * v1)
    assert r.cycles == cycles
    assert abs(r.amplitude - g0) < 1e-12 * g0
    assert np.max(np.abs(r.elastic_coefficients - padded(list(e.values()), 8))) < TOL * scale
    assert np.max(np.abs(w * r.viscous_coefficients - w * padded(list(v.values()), 8))) < (
        TOL * scale
    )
    assert abs(r.minimum_strain_modulus - (e[1] - 3 * e[3] + 5 * e[5])) < TOL * scale
    assert abs(r.large_strain_modulus - sum(e.values())) < TOL * scale
    assert abs(w * r.minimum_rate_viscosity - w * (v[1] - 3 * v[3])) < TOL * scale
    assert abs(w * r.large_rate_viscosity - w * sum(v.values())) < TOL * scale


# --- errors -----------------------------------------------------------------------------------

T_OK = np.linspace(0.0, 4 * np.pi, 201)
S_OK = np.sin(T_OK)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"time": T_OK[:-1]}, "same shape"),
        ({"stress": np.ones((201, 2))}, "stress must be a 1-D array"),
        ({"time": T_OK[:4], "strain": S_OK[:4], "stress": S_OK[:4]}, "at least 6 samples"),
        ({"strain": np.where(T_OK > 3, np.nan, S_OK)}, "strain must be finite"),
        ({"stress": np.where(T_OK > 3, np.inf, S_OK)}, "stress must be finite"),
        ({"time": np.where(T_OK > 3, 3.0, T_OK)}, "time must be strictly increasing"),
        ({"time": T_OK[::-1]}, "time must be strictly increasing"),
        ({"strain": np.zeros_like(T_OK)}, "strain has zero amplitude"),
        ({"amplitude": 0.0}, "amplitude must be a positive"),
        ({"frequency": -1.0}, "frequency must be a positive"),
        ({"frequency": float("nan")}, "frequency must be a positive"),
        ({"n_harmonics": 0}, "n_harmonics must be a positive integer"),
        ({"n_harmonics": 2.5}, "n_harmonics must be a positive integer"),
        ({"frequency": 0.4}, "at least one full period"),
        ({"time": T_OK[:80], "strain": S_OK[:80], "stress": S_OK[:80]}, "at least one full period"),
    ],
)
def test_errors(kwargs, message):
    arguments = {"time": T_OK, "strain": S_OK, "stress": 2 * S_OK}
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=message):
        analyse_oscillation(**arguments)


# --- tutorial ---------------------------------------------------------------------------------
