"""Oscillatory shear: closed forms, the linear limit, symmetry, shooting vs integration."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rheoframe as rf
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel
from rheoframe.protocols import AmplitudeSweep, FrequencySweep, Oscillatory
from rheoframe.solving.linear import linear_moduli

MODELS = [Maxwell(modulus=2.0, relaxation_time=0.5), FluidityMaxwell(), TissueModel(p0=3.7),
          TissueModel(p0=4.0)]
IDS = ["Maxwell", "FluidityMaxwell", "solid", "liquid"]


@settings(max_examples=10)
@given(w=st.floats(0.05, 20), lam=st.floats(0.1, 5), g0=st.floats(1e-3, 5))
def test_maxwell_saos_closed_form_at_any_amplitude(w, lam, g0):
    """UCM's shear stress is linear in the strain history: G', G'' exact at any g0."""
    m = Maxwell(modulus=1.5, relaxation_time=lam)
    res = Oscillatory(g0, w).run(m)
    wl = w * lam
    assert res.storage_modulus == pytest.approx(1.5 * wl**2 / (1 + wl**2), rel=1e-6)
    assert res.loss_modulus == pytest.approx(1.5 * wl / (1 + wl**2), rel=1e-6)
    assert res.periodicity < 1e-6


def test_linear_moduli_closed_forms():
    w = np.logspace(-2, 2, 9)
    Gp, Gpp = linear_moduli(Maxwell(modulus=2.0, relaxation_time=0.5), w)
    wl = 0.5 * w
    np.testing.assert_allclose(Gp, 2 * wl**2 / (1 + wl**2), rtol=1e-8)
    np.testing.assert_allclose(Gpp, 2 * wl / (1 + wl**2), rtol=1e-8)
    for model, g in ((TissueModel(p0=3.7), 0.15), (TissueModel(p0=4.0), 0.0),
                     (FluidityMaxwell(modulus=3.0), 3.0)):
        Gp, Gpp = linear_moduli(model, w)
        np.testing.assert_allclose(Gp, g, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(Gpp, 0.0, atol=1e-12)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@settings(max_examples=6)
@given(log_g0=st.floats(-4, -2.5), log_w=st.floats(-1, 1))
def test_small_amplitude_limit_is_the_linear_response(model, log_g0, log_w):
    """Oscillatory at g0 and g0/2 against the linear calculation: the deviation is O(g0)
    (the |gd|-driven fluidity and perimeter shifts), so halving g0 halves it."""
    g0, w = 10.0**log_g0, 10.0**log_w
    Gp, Gpp = (x[0] for x in linear_moduli(model, [w]))
    dev = []
    for amp in (g0, g0 / 2):
        res = Oscillatory(amp, w).run(model)
        dev.append(abs(complex(res.storage_modulus - Gp, res.loss_modulus - Gpp)))
    scale = max(abs(complex(Gp, Gpp)), 1.0)
    if dev[0] < 1e-7 * scale:                  # exactly linear (UCM): nothing to scale
        return
    assert dev[0] < 5 * g0 * scale
    assert dev[0] / dev[1] == pytest.approx(2.0, rel=0.1)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_odd_symmetry_and_invariants_at_large_amplitude(model):
    res = Oscillatory(2.0, 1.0).run(model)
    a, r = res.analysis, res.response
    assert a.even_harmonic_ratio < 1e-6                 # Sigma(-gamma) = -Sigma(gamma)
    if not isinstance(model, Maxwell):
        assert a.odd_intensity_ratios[0] > 1e-3            # nonlinear: third harmonic
    c = r["orientation"] + np.eye(2)
    assert np.all(c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2 > 0)
    if isinstance(model, TissueModel):
        assert np.all(r["perimeter"] >= model.p0)


@pytest.mark.parametrize("model", MODELS[1:], ids=IDS[1:])
def test_shooting_equals_plain_integration(model):
    shoot = Oscillatory(0.05, 2.0).run(model)
    plain = Oscillatory(0.05, 2.0, method="integrate", tol=1e-9).run(model)
    assert plain.periods > shoot.periods
    np.testing.assert_allclose(shoot.response.shear_stress, plain.response.shear_stress,
                               rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@pytest.mark.parametrize("g0,w", [(1e-4, 1e-2), (1e-4, 1e2), (10.0, 1e-2), (10.0, 10.0)])
def test_runs_clean_over_amplitudes_and_frequencies(model, g0, w):
    res = Oscillatory(g0, w).run(model)
    r = res.response
    assert np.all(np.isfinite(r.stress)) and res.periodicity <= 1e-6
    c = r["orientation"] + np.eye(2)
    assert np.all(c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2 > 0)


def test_sweeps():
    m = TissueModel(p0=3.7)
    # the perimeter's |gd|-driven lag adds ~ (2/pi) tau_p g0 w / (p0* - p0) to G'
    fs = FrequencySweep(np.logspace(-1, 1, 4), amplitude=1e-5).run(m)
    np.testing.assert_allclose(fs.storage_modulus, 0.15, rtol=1e-3)
    amp = AmplitudeSweep(np.array([1e-2, 0.3, 1.0, 3.0]), frequency=1.0).run(m)
    cols = amp.columns()
    assert list(cols)[:3] == ["amplitude", "storage_modulus", "loss_modulus"]
    assert np.all(np.diff(cols["I3_over_I1"]) > 0)           # nonlinearity grows with g0
    assert len(amp.to_dataframe()) == 4


def test_bad_input():
    for kwargs, name in (({"amplitude": 0.0, "frequency": 1.0}, "amplitude"),
                         ({"amplitude": 1.0, "frequency": -1.0}, "frequency"),
                         ({"amplitude": 1.0, "frequency": 1.0, "cycles": 0}, "cycles"),
                         ({"amplitude": 1.0, "frequency": 1.0, "method": "x"}, "method")):
        with pytest.raises(ValueError, match=name):
            Oscillatory(**kwargs)
    with pytest.raises(ValueError, match="frequency"):
        rf.Flow.oscillatory_shear(1.0, 0.0)
