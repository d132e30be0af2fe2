"""Periodic states as a material capability (rheoframe.solving.periodic): against the closed form,
the protocol reading it unchanged, the one-run path of materials that cannot restart, and
bad input."""

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import Maxwell, TissueModel
from rheoframe.protocols import Oscillatory
from rheoframe.solving.periodic import SOLVER, PeriodicState, single_run

G, LAM = 1.5, 0.8


def _ucm_stress(t, g0, w):
    """UCM's periodic shear stress, exact: G g0 (G'/G sin wt + G''/G cos wt)."""
    wl = w * LAM
    return G * g0 * (wl**2 * np.sin(w * t) + wl * np.cos(w * t)) / (1 + wl**2)


class Unrestartable(rf.Material):
    """Maxwell behind the bare material interface: no restart, so one run."""

    def __init__(self, model):
        self.model = model

    @property
    def parameters(self):
        return self.model.parameters

    def respond(self, flow, times, **options):
        return self.model.respond(flow, times, **options)


@pytest.mark.parametrize("method", ["shooting", "integrate"])
@pytest.mark.parametrize("g0,w", [(0.1, 2.0), (3.0, 0.5)])
def test_maxwell_periodic_state_is_the_closed_form(method, g0, w):
    flow = rf.Flow.oscillatory_shear(g0, w)
    p = Maxwell(modulus=G, relaxation_time=LAM).periodic_state(flow, method=method, tol=1e-9)
    assert isinstance(p, PeriodicState) and p.periodicity <= 1e-9
    r = p.response
    assert r.time.size == 257 and r.info["solver"] == SOLVER.describe()
    period = 2 * np.pi / w
    assert r.time[-1] - r.time[0] == pytest.approx(period, rel=1e-12)
    np.testing.assert_allclose(r.shear_stress, _ucm_stress(r.time, g0, w), rtol=1e-6,
                               atol=1e-8 * G * g0)


def test_the_protocol_only_reads_the_periodic_state():
    """Oscillatory's result is the material's periodic state, number for number."""
    m = TissueModel(p0=3.7)
    osc = Oscillatory(0.5, 1.0)
    res = osc.run(m)
    p = m.periodic_state(osc.flow)
    np.testing.assert_array_equal(res.response.stress, p.response.stress)
    np.testing.assert_array_equal(res.response.time, p.response.time)
    assert (res.periodicity, res.periods) == (p.periodicity, p.periods)


def test_a_material_that_cannot_restart_is_run_once():
    """One run of `cycles` periods from rest: its last period is the periodic state (UCM
    forgets its start at rate 1/lambda: after 12 periods of w = 2, e^-30)."""
    g0, w = 0.2, 2.0
    flow = rf.Flow.oscillatory_shear(g0, w)
    once = Unrestartable(Maxwell(modulus=G, relaxation_time=LAM)).periodic_state(
        flow, cycles=12, points_per_cycle=64, solver=rf.Rosenbrock(rtol=1e-10))
    r = once.response
    assert once.periods == 12 and r.time.size == 12 * 64 + 1
    assert r.time[once.window].size == 65 and once.periodicity < 1e-8
    np.testing.assert_allclose(r.shear_stress[once.window],
                               _ucm_stress(r.time[once.window], g0, w), rtol=1e-6,
                               atol=1e-8 * G * g0)
    with pytest.raises(ValueError, match="cycles = 1 must be >= 2"):
        single_run(Unrestartable(Maxwell()), flow, cycles=1)
    with pytest.raises(rf.SolverError, match="not periodic after 2 periods"):
        single_run(Unrestartable(Maxwell(relaxation_time=100.0)), flow, cycles=2, tol=1e-6)


def test_bad_input_names_the_setting():
    m = Maxwell()
    with pytest.raises(ValueError, match="flow must be a periodic Flow"):
        m.periodic_state(rf.Flow.simple_shear(1.0))
    flow = rf.Flow.oscillatory_shear(0.1, 1.0)
    for name, value in (("tol", 2.0), ("cycles", 0), ("points_per_cycle", 1),
                        ("method", "newton"), ("max_cycles", 0)):
        with pytest.raises(ValueError, match=name):
            m.periodic_state(flow, **{name: value})
    with pytest.raises(TypeError, match="solver must be a rheoframe Solver"):
        m.periodic_state(flow, solver="LSODA")
