"""The integrators: convergence order, agreement between methods, dense output."""

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import FluidityMaxwell, TissueModel


def _final_error(solver, model, rate=0.1, strain=20.0):
    times = np.array([0.0, strain / rate])
    ref = model.respond(rf.Flow.simple_shear(rate), times, solver=rf.Scipy(rtol=1e-13))
    r = model.respond(rf.Flow.simple_shear(rate), times, solver=solver)
    return np.abs(r.stress - ref.stress).max(), r.info["stats"]["steps"]


@pytest.mark.parametrize("method,rate,hs,low,high", [
    ("RODAS5", 1.0, (0.1, 0.05, 0.025), 4.7, 5.3),
    # RODAS4's error constant makes it look better than 4 until h is tiny (5.2 -> 4.9)
    ("RODAS4", 0.1, (0.2, 0.1, 0.05), 3.7, 5.2),
    ("RODAS5P", 1.0, (0.1, 0.05, 0.025), 4.7, 5.3),
])
def test_convergence_order(method, rate, hs, low, high):
    """With fixed steps h the error at the end falls like h**order (nonlinear problem); a
    wrong coefficient drops the order to 1 or 2."""
    errs = []
    for h in hs:
        solver = rf.Rosenbrock(method, rtol=0.5, atol=1e3, first_step=h, max_step=h)
        err, steps = _final_error(solver, FluidityMaxwell(), rate=rate, strain=4.0)
        assert steps == round(4.0 / h)
        errs.append(err)
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert low < slope < high


@pytest.mark.parametrize("solver", [rf.Rosenbrock("RODAS4", rtol=1e-9),
                                    rf.Rosenbrock("RODAS5P", rtol=1e-9),
                                    rf.Scipy("BDF", rtol=1e-9, atol=1e-16),
                                    rf.Scipy("LSODA", rtol=1e-9, atol=1e-16),
                                    rf.Odeint(rtol=1e-10, atol=1e-16)],
                         ids=["RODAS4", "RODAS5P", "BDF", "LSODA", "odeint"])
def test_methods_agree_on_the_tissue_model(solver):
    m = TissueModel(p0=3.7)
    proto = rf.protocols.Startup(1e-3, 10.0, n=101)
    ref = proto.run(m)
    r = proto.run(m, solver=solver)
    np.testing.assert_allclose(r.stress, ref.stress, rtol=2e-6, atol=1e-9)
    assert r.info["stats"]["rhs_evaluations"] > 0


def test_default_dense_output_is_accurate_between_steps():
    """Outputs fall between steps; the 4th-order continuous extension keeps them at the
    accuracy of the steps themselves."""
    m = TissueModel(p0=3.6)
    proto = rf.protocols.Startup(1e-3, 10.0, n=2001)
    r, ref = proto.run(m), proto.run(m, solver=rf.Scipy(rtol=1e-12))
    assert r.info["stats"]["steps"] < 400
    rel = np.abs(r.shear_stress - ref.shear_stress)[1:] / np.abs(ref.shear_stress[1:])
    assert rel.max() < 1e-6


def test_odeint_has_no_events():
    with pytest.raises(ValueError, match="events"):
        rf.protocols.Startup(1.0, 1.0, n=3, threshold=0.1).run(TissueModel(p0=3.7),
                                                               solver=rf.Odeint())


def test_a_bounded_copy_forgets_what_its_original_derived():
    """A solver memoizes what it derives from its settings (the chosen method, the kernel's
    setting tuples); :meth:`Solver.bounded` copies the solver, so the copy must not inherit
    choices made under the old ``max_step``."""
    solver = rf.solvers.Auto(rtol=1e-6)
    TissueModel(p0=3.8).respond(rf.Flow.simple_shear(1e-2), np.linspace(0.0, 100.0, 11),
                                solver=solver)
    bounded = solver.bounded(1e-3)
    assert bounded.choose().max_step == 1e-3
    assert solver.choose().max_step == solver.max_step
