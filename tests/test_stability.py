"""Numerical stability: startup and flow curves run clean over rates 1e-9..1e3."""

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel

MODELS = [Maxwell(), FluidityMaxwell(), TissueModel(p0=3.7), TissueModel(p0=4.0)]
IDS = ["Maxwell", "FluidityMaxwell", "solid", "liquid"]


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@pytest.mark.parametrize("rate", [1e-9, 1e-6, 1e-3, 1.0, 1e3])
def test_startup_runs_clean(model, rate):
    r = rf.protocols.Startup(rate, 20.0, n=201).run(model)
    assert np.all(np.isfinite(r.stress))
    c = r["orientation"] + np.eye(2)
    assert np.all(c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2 > 0)
    if isinstance(model, TissueModel):
        assert np.all(r["perimeter"] >= model.p0)
    if isinstance(model, TissueModel) and rate <= 1.0:
        # sigma relaxes over a strain 1/b, b = beta/(1 + tau0 gd/2) > 1.3 here: by strain
        # 20 the startup has reached the closed-form steady state (at gd = 1e3, 1/b = 250)
        steady = rf.protocols.FlowCurve([rate]).run(model).shear_stress[0]
        assert r.shear_stress[-1] == pytest.approx(steady, rel=1e-5)


@pytest.mark.parametrize("model", MODELS[1:], ids=IDS[1:])
def test_flow_curve_runs_clean(model):
    rates = np.logspace(-9, 3, 25)
    f = rf.protocols.FlowCurve(rates).run(model)
    assert np.all(np.isfinite(f.stress)) and np.all(np.diff(f.shear_stress) > 0)
