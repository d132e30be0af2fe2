"""Piecewise flows: one FlowHistory equals the chained phases, on any material."""

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import Maxwell, TissueModel
from rheoframe.models.vertex import VertexModel
from rheoframe.protocols import Cessation, StepStrain


def test_history_validation_and_strain():
    h = rf.FlowHistory((rf.Flow.simple_shear(2.0), rf.Flow.simple_shear(-1.0)), (1.0, 3.0))
    np.testing.assert_allclose(h.strain([0.0, 0.5, 1.0, 2.0, 4.0, 9.0]),
                               [0.0, 1.0, 2.0, 1.0, -1.0, -1.0])
    with pytest.raises(ValueError, match="durations"):
        rf.FlowHistory((rf.Flow.simple_shear(1.0),), (0.0,))
    with pytest.raises(ValueError, match="pattern"):
        rf.FlowHistory((rf.Flow.simple_shear(1.0), rf.Flow.planar_extension(1.0)), (1, 1))


@pytest.mark.parametrize("model", [Maxwell(relaxation_time=0.5), TissueModel(p0=3.7),
                                   TissueModel(p0=4.0)], ids=["Maxwell", "solid", "liquid"])
def test_history_equals_chained_phases(model):
    rate, stop = 0.5, 4.0
    history = rf.FlowHistory((rf.Flow.simple_shear(rate), rf.Flow.simple_shear(0.0)),
                             (stop, np.inf))
    times = np.linspace(0.0, 10.0, 21)
    one = model.respond(history, times)
    first = model.respond(rf.Flow.simple_shear(rate), times[times <= stop])
    state = {k: v[-1] for k, v in first.fields.items()}
    second = model.respond(rf.Flow.simple_shear(0.0), times[times >= stop] - stop,
                           initial=state)
    chained = np.concatenate([first.stress, second.stress[1:]])
    np.testing.assert_allclose(one.stress, chained, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(one.strain, np.minimum(times, stop) * rate)


def test_step_strain_and_cessation_run_on_the_vertex_model():
    vertex = VertexModel(p0=3.6, n_cells=32, seed=0)
    step = StepStrain(0.05, 2.0, n=11, ramp_time=0.05, spacing="linear").run(vertex)
    assert step.time[0] == 0.0 and np.all(step.strain == 0.05)
    G = np.asarray(step.relaxation_modulus)
    assert np.all(np.isfinite(G)) and G[0] > 0
    stop = Cessation(1.0, 0.05, 2.0, n=11, spacing="linear").run(vertex)
    assert np.all(np.isfinite(stop.shear_stress)) and stop.time[0] == 0.0
    np.testing.assert_allclose(stop.shear_stress[0], step.shear_stress[0], rtol=1e-9)
    with pytest.raises(ValueError, match="strain_before"):
        Cessation(1.0, None, 2.0).run(vertex)
    with pytest.raises(TypeError):
        StepStrain(0.05, 2.0).run(vertex)
