import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel


def test_defaults_are_the_papers_fit():
    m = TissueModel(p0=3.7)
    assert m.parameters == {"C": 1.0, "tau0": 1.0, "p0": 3.7, "p0_star": 3.85, "alpha": 0.36,
                            "beta": 2.0, "tau_p": 0.1}


def test_p0_is_required():
    with pytest.raises(TypeError, match="p0"):
        TissueModel()


@pytest.mark.parametrize("name,value", [("tau_p", 0.0), ("tau_p", -1), ("beta", 0),
                                        ("p0", -3.0), ("alpha", -0.1), ("C", np.nan),
                                        ("tau0", -1.0), ("C", np.inf)])
def test_bad_parameters_name_the_parameter(name, value):
    kwargs = {"p0": 3.7, name: value}
    with pytest.raises(ValueError, match=f"^{name} = .* allowed range"):
        TissueModel(**kwargs)


@pytest.mark.parametrize("value", ["3.7", True, np.True_, None, 3.7 + 0j, [3.7]])
def test_parameters_must_be_real_numbers(value):
    # issue 8: p0="3.7" was silently accepted and p0=True became 1
    with pytest.raises(TypeError, match=r"^p0 must be a real number \(0 < p0 < inf\)"):
        TissueModel(p0=value)


def test_unknown_parameter():
    with pytest.raises(TypeError, match="no parameter"):
        Maxwell(viscosity=1.0)


def test_immutable_and_replace():
    m = Maxwell(modulus=2.0)
    with pytest.raises(AttributeError):
        m.modulus = 3.0
    assert m.replace(modulus=3.0).modulus == 3.0 and m.modulus == 2.0
    assert Maxwell(modulus=2.0) == m and hash(Maxwell(modulus=2.0)) == hash(m)


@pytest.mark.parametrize("p0", [3.6, 4.0])
def test_initial_perimeter_below_min_raises(p0):
    m = TissueModel(p0=p0)
    low = min(p0, m.p0_star) - 1e-3
    with pytest.raises(ValueError, match="perimeter"):
        rf.protocols.Startup(1e-3, 1.0, n=3).run(m, initial={"perimeter": low})


def test_initial_state_checks():
    m = TissueModel(p0=3.7)
    with pytest.raises(ValueError, match="fluidity"):
        m.respond(rf.Flow.simple_shear(1e-3), [0, 1], initial={"fluidity": -1.0})
    with pytest.raises(ValueError, match="positive definite"):
        m.respond(rf.Flow.simple_shear(1e-3), [0, 1],
                  initial={"orientation": np.diag([-2.0, 0.0])})
    with pytest.raises(ValueError, match="symmetric"):
        m.respond(rf.Flow.simple_shear(1e-3), [0, 1],
                  initial={"orientation": np.array([[0.0, 0.1], [0.0, 0.0]])})
    with pytest.raises(ValueError, match="unknown"):
        m.respond(rf.Flow.simple_shear(1e-3), [0, 1], initial={"shape": 1.0})


def test_bad_times_and_rates():
    m = FluidityMaxwell()
    with pytest.raises(ValueError, match="times"):
        m.respond(rf.Flow.simple_shear(1.0), [0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="rate"):
        rf.protocols.Startup(rate=-1.0, strain=1.0)
    with pytest.raises(ValueError, match="strain"):
        rf.protocols.Startup(rate=1.0, strain=0.0)
    with pytest.raises(ValueError, match="n"):
        rf.protocols.Startup(rate=1.0, strain=1.0, n=1)
    with pytest.raises(ValueError, match="rates"):
        rf.protocols.FlowCurve(rates=[1.0, -1.0])


def test_solver_options_are_validated():
    with pytest.raises(ValueError, match="rtol"):
        rf.Rosenbrock(rtol=0.0)
    with pytest.raises(ValueError, match="atol"):
        rf.Rosenbrock(atol=-1.0)
    with pytest.raises(ValueError, match="method"):
        rf.Rosenbrock(method="RK45")
    with pytest.raises(ValueError, match="unknown variables"):
        rf.protocols.Startup(1.0, 1.0, n=3).run(Maxwell(), solver=rf.Rosenbrock(
            atol={"perimeter": 1e-9}))


def test_solver_failure_names_model_and_clock():
    with pytest.raises(rf.SolverError, match=r"Maxwell.*rate 1.*clock"):
        rf.protocols.Startup(1.0, 100.0, n=3).run(Maxwell(),
                                                  solver=rf.Rosenbrock(max_steps=3))
